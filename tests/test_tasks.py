"""Task detectors on scripted scenes: each subtask fires when its situation is staged (objects
teleported into the hand, off the table edge, into the box ...), in the paper's order, and
success follows the last one. The scenes are real MuJoCo states with real contacts."""
import numpy as np
import pytest

from sim_scripts import flipped, open_hand, pinch_at
from star_sim_bridge.config import SimConfig
from star_sim_bridge.simulator import Simulation

AIR = np.array([0.45, -0.25, 0.98])   # a point in front of the right shoulder, above the table


def make_sim(task: str, seed: int = 0) -> Simulation:
    return Simulation(SimConfig.load(task=task, seed=seed, realtime=False))


def detect(sim: Simulation) -> str:
    """Run the detectors on the current state; the completion sequence, e.g. "110"."""
    sim.detect()
    return sim.episode_status().sequence


def on_table(sim: Simulation, x: float, y: float, height: float) -> np.ndarray:
    """A position whose object just touches the table top (``height``: its lowest point)."""
    return np.array([x, y, float(sim.task.table["height"]) + height - 0.0002])


def test_earbud_flipping_grasp_rotate_release():
    sim = make_sim("earbud_flipping")
    assert detect(sim) == "000"
    # Sequential: a flipped earbud on the table is no release before a grasp and a rotation.
    sim.teleport(objects={"earbud": (on_table(sim, 0.5, -0.2, 0.0115), flipped())})
    assert detect(sim) == "000"
    sim.reset(0)
    point = pinch_at(sim, "right", AIR)
    sim.teleport(objects={"earbud": (point, (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "100"                  # grasped: thumb + index, off the table
    sim.teleport(objects={"earbud": (point, flipped())})
    assert detect(sim) == "110"                  # turned over in the hand
    open_hand(sim, "right")
    sim.teleport(objects={"earbud": (on_table(sim, 0.5, -0.15, 0.0115), flipped())})
    assert detect(sim) == "111"                  # put down flipped, hand off it
    status = sim.episode_status()
    assert status.success and status.task_completion_rate == 1.0
    sim.reset(1)
    assert detect(sim) == "000" and sim.episode_status().seed == 1


def test_stacked_book_retrieval_pull_grasp_retrieve_place():
    sim = make_sim("stacked_book_retrieval")
    start = sim.tracker.query.pose("target_book")[0]
    assert detect(sim) == "0000"
    pulled = start + [-0.03, 0.0, 0.0]
    sim.teleport(objects={"target_book": (pulled, (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "1000"                 # pulled 3 cm out of its slot
    pinch_at(sim, "right", pulled + [-0.06, 0.0, 0.09])
    assert detect(sim) == "1100"                 # pinched at its top front corner, still in the row
    point = pinch_at(sim, "right", AIR)
    sim.teleport(objects={"target_book": (point, (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "1110"                 # out of the shelf, the others still standing
    open_hand(sim, "right")
    sim.teleport(objects={"target_book": (on_table(sim, 0.42, 0.05, 0.105), (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "1111" and sim.episode_status().success


def test_stacked_book_retrieval_is_not_safe_when_a_neighbour_topples():
    sim = make_sim("stacked_book_retrieval")
    start = sim.tracker.query.pose("target_book")[0]
    sim.teleport(objects={"target_book": (start + [-0.03, 0, 0], (1.0, 0.0, 0.0, 0.0))})
    pinch_at(sim, "right", start + [-0.09, 0.0, 0.09])
    assert detect(sim) == "1100"
    sim.teleport(objects={"book_2": (on_table(sim, 0.45, 0.3, 0.014), (0.7071, 0.7071, 0.0, 0.0))})
    point = pinch_at(sim, "right", AIR)
    sim.teleport(objects={"target_book": (point, (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "1100"                 # a toppled neighbour: not safely retrieved


def test_postcard_retrieval_slide_grasp_place():
    sim = make_sim("postcard_retrieval")
    assert detect(sim) == "000"
    edge = sim.task.table["center"][0] - sim.task.table["half_size"][0]
    sim.teleport(objects={"postcard": (on_table(sim, edge + 0.075 - 0.03, -0.12, 0.0015),
                                       (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "100"                  # 3 cm over the table's front edge
    point = pinch_at(sim, "right", AIR)
    sim.teleport(objects={"postcard": (point, (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "110"
    open_hand(sim, "right")
    sim.teleport(objects={"postcard": (on_table(sim, 0.55, 0.28, 0.005 + 0.0015),
                                       (1.0, 0.0, 0.0, 0.0))})
    assert detect(sim) == "111" and sim.episode_status().success


def test_multi_object_grasping_counts_subtasks_independently():
    """The paper's example: the first object neither grasped nor disposed -> 01011111, 0.75."""
    sim = make_sim("multi_object_grasping")
    assert detect(sim) == "00000000"
    top = float(sim.task.table["height"])
    bin_floor = top + 0.006

    def grasp(side, obj, where):
        point = pinch_at(sim, side, where)
        sim.teleport(objects={obj: (point, (1.0, 0.0, 0.0, 0.0))})

    def dispose(obj, height):
        sim.teleport(objects={obj: (np.array([0.56, 0.0, bin_floor + height]), (1.0, 0.0, 0.0, 0.0))})

    grasp("left", "can", AIR * [1, -1, 1])
    assert detect(sim) == "01000000"
    dispose("can", 0.05)
    assert detect(sim) == "01010000"
    grasp("right", "bottle_cap", AIR)
    assert detect(sim) == "01011000"
    grasp("right", "snack_box", AIR + [0.0, 0.03, 0.0])
    assert detect(sim) == "01011100"
    open_hand(sim, "right")
    dispose("bottle_cap", 0.008)
    dispose("snack_box", 0.06)
    assert detect(sim) == "01011111"
    status = sim.episode_status()
    assert status.task_completion_rate == pytest.approx(0.75) and not status.success
    grasp("left", "paper_ball", AIR * [1, -1, 1])
    assert detect(sim) == "11011111"
    open_hand(sim, "left")
    dispose("paper_ball", 0.09)
    assert detect(sim) == "11111111" and sim.episode_status().success



def test_the_earbud_tables_mat_gives_under_a_press():
    """The earbud task's table top is soft (task file ``table: mat:``): pressed with 1 N the
    earbud sinks over a millimetre into it, on the same top without the mat less than 0.3 mm
    (the roll's tolerance to a pinch height error comes from this)."""
    import dataclasses

    import mujoco

    from star_sim_bridge.expert.earbud import lowest_point_below
    from star_sim_bridge.scene import scene_mjcf
    from star_sim_bridge.tasks.spec import load_task

    soft = load_task("earbud_flipping")
    assert "mat" in soft.table
    rigid = dataclasses.replace(soft, table={k: v for k, v in soft.table.items() if k != "mat"})
    semi_axes = np.asarray(soft.objects[0]["geoms"][0]["size"], dtype=float)
    sink = {}
    for name, spec in (("soft", soft), ("rigid", rigid)):
        model = mujoco.MjModel.from_xml_string(scene_mjcf(spec, 0.002))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        earbud = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "earbud")
        data.xfrc_applied[earbud, 2] = -1.0
        for _ in range(500):
            mujoco.mj_step(model, data)
        pose = np.concatenate([data.xpos[earbud], data.xquat[earbud][[1, 2, 3, 0]]])
        lowest = pose[2] - lowest_point_below(pose, semi_axes)
        sink[name] = float(spec.table["height"]) - lowest
    assert sink["soft"] > 1e-3 and 0.0 < sink["rigid"] < 3e-4, sink
