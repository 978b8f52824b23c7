"""The scripted experts play their tasks in the sim without ROS (``rollout``): one seed each,
with the command timing of a loaded machine."""
import numpy as np
import pytest

from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES
from star_sim_bridge.config import SimConfig
from star_sim_bridge.expert import plan_episode
from star_sim_bridge.expert.rollout import observe, rollout
from star_sim_bridge.expert.script import (MAX_EE_SPEED_M_S, Observation, Phase, Script,
                                           _hand_limits)
from star_sim_bridge.simulator import Simulation


def play(sim: Simulation, first, seconds: float):
    """The task's expert (variation seed 1) played from ``first`` with command jitter: (expert,
    final episode status, the phases it went through in order)."""
    expert = plan_episode(sim.task, sim.seed, first, variation_seed=1)
    phases = []

    def act(obs):
        command = expert.action(obs)
        if not phases or phases[-1] != expert.phase:
            phases.append(expert.phase)
        return command

    status = rollout(sim, act, seconds, jitter_rng=np.random.default_rng(0),
                     done=lambda: expert.done)
    return expert, status, phases


def test_book_expert_tips_grasps_draws_out_and_stands_the_book():
    # seed 0: the target stands in the middle slot, neighbours on both sides (the right hand)
    sim = Simulation(SimConfig.load(None, task="stacked_book_retrieval", seed=0, realtime=False,
                                    render={"width": 64, "height": 64}))
    first = observe(sim, 0.0)
    expert, status, phases = play(sim, first, 40.0)
    assert expert.done and status.sequence == "1111"          # pull, grasp, retrieve, place
    assert "attempt 1: pull" in phases and "attempt 1: grasp" in phases
    poses = dict(zip([o["name"] for o in sim.task.objects], sim.object_poses()))
    book, start = poses["target_book"], first.objects["target_book"]
    assert book[0] < start[0] - 0.12                              # on the table in front of the row
    assert rotations.to_matrix(book[3:])[2, 2] > np.cos(np.radians(5))   # standing upright
    for name in ("book_1", "book_2", "book_3", "book_4"):        # the others stay where they were
        assert np.linalg.norm(poses[name][:3] - first.objects[name][:3]) < 0.01


def test_earbud_expert_grasps_rolls_over_and_releases_the_earbud():
    # seed 0: the earbud's long axis lies 14 deg off the y axis; the right hand rolls it on its axle
    sim = Simulation(SimConfig.load(None, task="earbud_flipping", seed=0, realtime=False,
                                    render={"width": 64, "height": 64}))
    first = observe(sim, 0.0)
    expert, status, phases = play(sim, first, 30.0)
    assert expert.done and status.sequence == "111"           # grasp, rotate, release
    assert "attempt 1: roll" in phases and "attempt 2: reach" not in phases
    earbud = sim.object_poses()[0]
    assert rotations.to_matrix(earbud[3:])[2, 2] < np.cos(np.radians(170))   # upside down
    assert 0.02 < np.linalg.norm(earbud[:2] - first.objects["earbud"][:2]) < 0.08   # rolled along


def test_an_earbud_pinched_off_its_centre_does_not_swing_about_the_pinch_on_the_lift():
    # The pads' torsional friction (a fingertip's contact patch) holds its orientation: with point
    # contacts alone, pinched 4 mm off its centre (as a policy may), it turned ~60 deg in the air.
    sim = Simulation(SimConfig.load(None, task="earbud_flipping", seed=0, realtime=False,
                                    render={"width": 64, "height": 64}))
    expert = plan_episode(sim.task, 0, observe(sim, 0.0), variation_scale=0.0)
    planner = expert.make.__self__
    planner.offset = np.array([0.0, 0.004])           # along the axle, across it (m)
    tilts = []

    def act(obs):
        command = expert.action(obs)
        if expert.phase in ("attempt 1: lift", "attempt 1: set down"):
            tilts.append(float(np.degrees(np.arccos(rotations.to_matrix(
                obs.objects["earbud"][3:])[2, 2]))))
        return command

    rollout(sim, act, 6.0, done=lambda: expert.phase == "attempt 1: roll")
    assert expert.phase == "attempt 1: roll" and len(tilts) > 20
    assert max(tilts) < 20.0


def test_postcard_expert_slides_hands_over_and_drops_the_card_into_the_box():
    # seed 0: the card lies flat on the right; the right hand slides it over the edge, the left
    # pinches the overhang and drops it into the box on the left
    sim = Simulation(SimConfig.load(None, task="postcard_retrieval", seed=0, realtime=False,
                                    render={"width": 64, "height": 64}))
    first = observe(sim, 0.0)
    expert = plan_episode(sim.task, 0, first, variation_seed=1)
    status = rollout(sim, expert.action, 40.0, jitter_rng=np.random.default_rng(0),
                     done=lambda: expert.done)
    assert expert.done and status.sequence == "111"           # slide, grasp, place
    card, box = sim.object_poses()[0], sim.task.regions["box"]
    assert np.all(np.abs(card[:2] - box.center[:2]) < box.half_size[:2])   # inside the box
    assert card[1] > first.objects[sim.task.objects[0]["name"]][1] + 0.1  # handed over leftward


def test_a_script_move_stays_within_the_ee_speed_limit_and_the_hand_limits():
    # 0.6 m in a phase of 0.5 s would peak at 2.3 m/s, beyond the policy node's 0.6 m/s step
    # limit (a replay of it would be cut); the script stretches the move instead
    start = np.zeros(64)
    for side in ("left", "right"):
        start[EE_SLICES[side].start + 6] = 1.0                  # identity quaternions
    low, _ = _hand_limits()
    start[HAND_SLICES["left"]] = low - 0.001                     # measured a hair past the limits
    goal = start[EE_SLICES["left"]].copy()
    goal[0] += 0.6
    script = Script(start, [Phase("reach", 0.5, {"left_ee": goal})])
    commands, t = [], 0.0
    while not script.done:
        commands.append(script.action(Observation(t, start)))
        t += 1.0 / 30.0
    x = np.array([c[EE_SLICES["left"].start] for c in commands])
    assert x[-1] == pytest.approx(0.6, abs=1e-6)
    assert np.diff(x).max() * 30.0 <= MAX_EE_SPEED_M_S * 1.01
    assert t >= 1.875 * 0.6 / MAX_EE_SPEED_M_S
    assert all(np.all(c[HAND_SLICES["left"]] >= low - 1e-6) for c in commands)   # inside them


@pytest.mark.parametrize("task", ["earbud_flipping", "postcard_retrieval"])
def test_variation_scale_zero_gives_every_variation_seed_the_nominal_plan(task):
    sim = Simulation(SimConfig.load(None, task=task, seed=0, realtime=False,
                                    render={"width": 64, "height": 64}))
    first = observe(sim, 0.0)
    later = Observation(1.0, first.state, first.tactile, first.objects)   # mid-reach

    def command(variation_seed: int, scale: float | None) -> np.ndarray:
        expert = plan_episode(sim.task, 0, first, variation_seed=variation_seed,
                              variation_scale=scale)
        expert.action(first)
        return expert.action(later)

    np.testing.assert_array_equal(command(0, 0.0), command(1, 0.0))
    assert not np.allclose(command(0, None), command(1, None))    # the config's scale: 1
    with pytest.raises(ValueError, match="variation scale"):
        plan_episode(sim.task, 0, first, variation_scale=-1.0)
