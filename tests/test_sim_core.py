"""The simulation core without ROS: seeded initial states, the tactile sensor on real contacts,
hand and arm commands, camera intrinsics against rendered geometry, the task files."""
import mujoco
import numpy as np
import pytest

from star_msgs_py.contract import CAMERAS, SIDES
from star_msgs_py.taxels import default_layout
from star_sim_bridge.config import RenderSettings, SimConfig
from star_sim_bridge.description.robot import camera_site
from star_sim_bridge.rendering import CameraRig
from star_sim_bridge.simulator import Simulation
from star_sim_bridge.tasks import spec
from star_sim_bridge.tasks.spec import TaskSpecError, available_tasks, load_task


def make_sim(task: str, seed: int = 0, **overrides) -> Simulation:
    return Simulation(SimConfig.load(task=task, seed=seed, realtime=False, **overrides))


@pytest.fixture(scope="module")
def scenes():
    """Scenes with things to press onto pads: a flat box (multi-object), an earbud."""
    return {"multi_object_grasping": make_sim("multi_object_grasping"),
            "earbud_flipping": make_sim("earbud_flipping")}


def test_task_files_cover_the_papers_tasks():
    assert available_tasks() == ["earbud_flipping", "multi_object_grasping", "postcard_retrieval",
                                 "stacked_book_retrieval"]
    assert load_task("earbud_flipping").subtask_names == ("grasp", "rotate", "release")
    assert load_task("stacked_book_retrieval").subtask_names == ("pull", "grasp", "retrieve", "place")
    assert load_task("postcard_retrieval").subtask_names == ("slide", "grasp", "place")
    assert len(load_task("multi_object_grasping").subtask_names) == 8
    with pytest.raises(TaskSpecError, match="known tasks"):
        load_task("no_such_task")


def test_malformed_task_files_raise_task_spec_errors(tmp_path, monkeypatch):
    (tmp_path / "torn.yaml").write_text("objects: [1,\n")
    (tmp_path / "empty.yaml").write_text("")
    monkeypatch.setattr(spec, "task_dir", lambda: tmp_path)
    with pytest.raises(TaskSpecError, match="not valid YAML"):
        load_task("torn")
    with pytest.raises(TaskSpecError, match="must be a mapping"):
        load_task("empty")


@pytest.mark.parametrize("task", ["earbud_flipping", "stacked_book_retrieval"])
def test_same_task_and_seed_give_the_same_initial_state(task):
    sim = make_sim(task, seed=3)
    first = sim.data.qpos.copy()
    sim.reset(5)
    other = sim.data.qpos.copy()
    sim.reset(3)
    np.testing.assert_array_equal(sim.data.qpos, first)
    assert np.abs(other - first).max() > 1e-3        # another seed, another scene
    np.testing.assert_array_equal(make_sim(task, seed=3).data.qpos, first)



def test_every_reset_starts_its_own_episode_even_without_a_step_between():
    sim = make_sim("earbud_flipping", seed=0)
    starts = [sim.episode_status().episode_start_ns]
    for seed in (1, 2):
        sim.reset(seed)                      # no physics step in between
        starts.append(sim.episode_status().episode_start_ns)
    assert starts == sorted(set(starts))     # distinct and increasing: episodes stay apart

def pad_frame(sim: Simulation, side: str, region: str):
    """Centre (world) of a pad's taxel sites and the pad's outward normal (the link's +x)."""
    layout = default_layout()
    taxels = range(*layout.region_slice(region).indices(layout.num_taxels))
    sites = [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_taxel_{i:03d}")
             for i in taxels]
    normal = sim.data.xmat[sim.model.site_bodyid[sites[0]]].reshape(3, 3)[:, 0]
    return sim.data.site_xpos[sites].mean(axis=0), normal


def turning(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MJCF quaternion rotating unit vector a onto unit vector b."""
    axis = np.cross(a, b)
    angle = np.arctan2(np.linalg.norm(axis), a @ b)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / np.linalg.norm(axis)])


# (scene, object, object axis turned onto the pad normal, distance of its pressing end from its
# origin): the box presses with a flat face, the earbud with the round end of its bud.
BOX = ("multi_object_grasping", "snack_box", (0.0, 0.0, 1.0), 0.015)
EARBUD = ("earbud_flipping", "earbud", (1.0, 0.0, 0.0), 0.011)


@pytest.mark.parametrize("side, region, presser, push", [
    ("right", "palm", BOX, 10.0),
    ("right", "index_distal", EARBUD, 3.0),
    ("left", "thumb_distal", EARBUD, 3.0),
    ("left", "middle_proximal", EARBUD, 3.0),
    ("right", "little_middle", EARBUD, 2.0),
])
def test_pressing_an_object_onto_one_pad_loads_exactly_that_pad(scenes, side, region, presser, push):
    task, obj, axis, reach = presser
    sim = scenes[task]
    sim.reset(0)
    layout = default_layout()
    sim.step(sense=True)
    for s in SIDES:   # nothing touches the hands yet: zero force, readings within noise
        assert np.all(sim.true_taxel_forces(s) == 0.0)
        assert sim.tactile(s)[0].max() < layout.sensor.contact_threshold_n
    # Fingers a little flexed, off their joint limits, so a pressed finger yields like a servo.
    sim.teleport(joints={f"{side}_{j}": 0.3 for j in ("thumb_mcp", "index_mcp", "middle_mcp",
                                                       "ring_mcp", "little_mcp")})
    center, normal = pad_frame(sim, side, region)
    sim.teleport(objects={obj: (center + normal * (reach + 0.0015), turning(np.array(axis), normal))})
    body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, obj)
    joint = sim.model.body_jntadr[body]
    qadr, dof = sim.model.jnt_qposadr[joint], sim.model.jnt_dofadr[joint]
    for _ in range(150):   # an indenter on a linear guide: pushes along the pad normal only
        center, normal = pad_frame(sim, side, region)
        weight = sim.model.body_mass[body] * sim.model.opt.gravity
        sim.data.xfrc_applied[body, :3] = -normal * push - weight
        sim.step(sense=True)
        center, normal = pad_frame(sim, side, region)
        depth = (sim.data.qpos[qadr:qadr + 3] - center) @ normal
        sim.data.qpos[qadr:qadr + 3] = center + normal * depth
        sim.data.qpos[qadr + 3:qadr + 7] = turning(np.array(axis), normal)
        sim.data.qvel[dof:dof + 6] = np.concatenate([normal * (sim.data.qvel[dof:dof + 3] @ normal),
                                                     np.zeros(3)])
    sim.data.xfrc_applied[body] = 0.0
    pad = np.zeros(layout.num_taxels, dtype=bool)
    pad[layout.region_slice(region)] = True
    true = sim.true_taxel_forces(side)
    # The push, in newtons. Each taxel reads the force along its own contact normal, and on the
    # domed skin those lean up to ~30 degrees off the pad normal: the sum may exceed the push.
    assert push * 0.95 <= true[pad].sum() <= push * 1.25
    assert np.all(true[~pad] == 0.0)
    assert np.all(sim.true_taxel_forces("right" if side == "left" else "left") == 0.0)
    reading = sim.tactile(side)[0]   # the sensor: what clears the dead zone, plus noise
    sensed = true[pad][true[pad] >= layout.sensor.dead_zone_n].sum()
    assert np.count_nonzero(reading[pad]) >= 1
    assert reading[pad].sum() == pytest.approx(sensed, rel=0.1, abs=0.1)
    assert np.all(reading[~pad] < layout.sensor.contact_threshold_n)


def test_sensor_model_dead_zone_saturation_noise():
    from star_sim_bridge.tactile import TaxelSensor
    layout = default_layout()
    sensor = TaxelSensor(layout.sensor, noise=True, seed=1)
    force = np.array([0.0, 0.02, 1.0, 100.0] * 50)
    out = sensor.read(force)
    assert np.all(out[0::4] == 0.0) and np.all(out[1::4] == 0.0)          # dead zone
    assert np.all(out[3::4] == layout.sensor.saturation_n)                 # saturation
    assert 0.0 < np.std(out[2::4] - 1.0) < 3 * layout.sensor.noise_std_n   # noise
    np.testing.assert_array_equal(TaxelSensor(layout.sensor, seed=1).read(force), out)


def test_hand_command_moves_actuated_and_coupled_joints():
    sim = make_sim("earbud_flipping")
    report = sim.command_hand("right", ["right_index_mcp", "right_thumb_mcp", "right_bogus"],
                              np.array([1.0, 9.0, 0.3]))
    assert report.unknown == ["right_bogus"] and report.clamped == ["right_thumb_mcp"]
    for _ in range(400):
        sim.step()
    q = dict(zip(sim.joint_names, sim.joint_state()[0]))
    assert q["right_index_mcp"] == pytest.approx(1.0, abs=0.02)
    assert q["right_index_pip"] == pytest.approx(1.1, abs=0.03)     # passive, coupled 1.1x
    assert q["right_thumb_mcp"] == pytest.approx(1.2, abs=0.02)     # clamped to its limit
    assert q["right_thumb_ip"] == pytest.approx(1.32, abs=0.03)
    assert q["left_index_mcp"] == pytest.approx(0.0, abs=0.01)
    at_limit = np.float32(1.6)                     # 1.6000000238: a limit sent as float32
    assert sim.command_hand("left", ["left_index_mcp"], np.array([at_limit])).clamped == []


def test_ee_command_reaches_a_reachable_target_and_approaches_an_unreachable_one():
    sim = make_sim("earbud_flipping")
    start = sim.ee_pose("left")
    target = start.copy()
    target[:3] += [0.06, -0.05, -0.10]
    reachable = sim.command_ee("left", target)
    assert reachable.converged and not reachable.out_of_reach
    for _ in range(1000):
        sim.step()
    assert np.linalg.norm(sim.ee_pose("left")[:3] - target[:3]) < 0.005
    far = target.copy()
    far[:3] = [2.0, 1.0, 1.0]
    result = sim.command_ee("left", far)
    assert not result.converged and result.position_error > 0.5 and result.out_of_reach
    low, high = sim.ik["left"].lower, sim.ik["left"].upper
    assert np.all(result.q_arm >= low) and np.all(result.q_arm <= high)


def test_base_follows_cmd_vel_in_its_own_frame_and_stops_after_the_timeout():
    sim = make_sim("earbud_flipping")
    sim.teleport(joints={"base_yaw": np.pi / 2})
    assert not sim.command_base(np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]))
    for _ in range(200):
        sim.step()
    q = dict(zip(sim.joint_names, sim.joint_state()[0]))
    assert q["base_y"] > 0.05 and abs(q["base_x"]) < 0.01     # forward is +y after a 90 deg turn
    for _ in range(500):
        sim.step()
    v = dict(zip(sim.joint_names, sim.joint_state()[1]))
    assert abs(v["base_y"]) < 0.01                              # cmd_vel older than 0.5 s: stop
    assert sim.command_base(np.array([9.0, 0.0, 0.0, 0.0, 0.0, 0.0]))   # limited


def segmentation_centroid(rig: CameraRig, sim: Simulation, camera: str, geom: int):
    """Pixel centroid of one geom in a segmentation render of ``camera``."""
    scene = rig.scenes[0][camera]
    scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
    scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
    rig.capture(sim.data, 0)
    pixels = rig.render(0, camera).astype(np.int64)
    segids = pixels[..., 0] + pixels[..., 1] * 256 + pixels[..., 2] * 65536 - 1
    ours = [g.segid for g in scene.geoms[:scene.ngeom]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == geom]
    mask = np.isin(segids, ours)
    rows, cols = np.nonzero(mask)
    return cols.mean(), rows.mean(), mask.sum()


@pytest.mark.parametrize("render", [RenderSettings(224, 224), RenderSettings()], ids=["224", "native"])
def test_camera_intrinsics_match_the_rendered_image(render):
    """A marker's rendered centroid lies where the published intrinsics project its centre."""
    sim = make_sim("multi_object_grasping")
    rig = CameraRig(sim.model, render)
    try:
        # The paper ball 30-35 cm in front of each camera, off its axis (beside the wrist
        # cameras' view of the hand, which would hide it).
        for camera, where in (("head_camera", [0.06, 0.04, 0.35]),
                              ("right_wrist_camera", [-0.08, 0.05, 0.30]),
                              ("left_wrist_camera", [0.08, -0.10, 0.30])):
            optical = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, camera_site(camera))
            rot = sim.data.site_xmat[optical].reshape(3, 3)
            point = sim.data.site_xpos[optical] + rot @ np.array(where)
            sim.teleport(objects={"paper_ball": (point, (1.0, 0.0, 0.0, 0.0))})
            ball = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "paper_ball")
            geom = sim.model.body_geomadr[ball]
            u, v, count = segmentation_centroid(rig, sim, camera, geom)
            k = rig.intrinsics[camera]
            x, y, z = rot.T @ (point - sim.data.site_xpos[optical])
            assert count > 20
            assert u == pytest.approx(k.fx * x / z + k.cx, abs=1.0)
            assert v == pytest.approx(k.fy * y / z + k.cy, abs=1.0)
            assert (k.width, k.height) == render.size(CAMERAS[camera])
    finally:
        rig.close()
