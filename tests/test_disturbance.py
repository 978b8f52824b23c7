"""Tracking disturbances for demonstrations (star_sim_bridge.disturbance): seeded smooth windows
within their bounds, applied to where the sim sends an arm or hand only while that hand touches
nothing, and a disturbed demonstration that still succeeds while its path leaves the
undisturbed one."""
import numpy as np

from star_msgs_py.contract import hand_joint_names
from star_sim_bridge.config import SimConfig
from star_sim_bridge.disturbance import Disturbances, DisturbanceSettings
from star_sim_bridge.expert import plan_episode
from star_sim_bridge.expert.rollout import observe, rollout
from star_sim_bridge.simulator import Simulation

TASK = "earbud_flipping"


def test_windows_are_seeded_smooth_and_within_their_bounds():
    settings = DisturbanceSettings(enabled=True, ee_m=0.01, ee_rad=0.05, hand_rad=0.08)
    first, again, other = (Disturbances(settings, s) for s in (3, 3, 4))
    times = np.arange(0.0, 30.0, 0.01)
    pose = np.array([0.5, -0.2, 0.9, 0.0, 0.0, 0.0, 1.0])
    moves = np.array([first.ee_target("right", t, pose) - pose for t in times])
    assert np.array_equal(moves, [again.ee_target("right", t, pose) - pose for t in times])
    assert not np.array_equal(moves, [other.ee_target("right", t, pose) - pose for t in times])
    shift = np.linalg.norm(moves[:, :3], axis=1)
    assert 0.002 < shift.max() <= 0.01 + 1e-12 and (shift == 0).mean() > 0.3   # windows, gaps
    hand = np.array([first.hand_offset("left", t) for t in times])
    assert 0.01 < np.abs(hand).max() <= 0.08
    window = first.windows["right"][0]
    for edge in (window.start_s, window.start_s + window.duration_s):
        assert np.allclose(first.ee_target("right", edge, pose), pose, atol=1e-9)   # smooth


def _sim(disturbed: bool, seed: int = 0) -> Simulation:
    return Simulation(SimConfig.load(None, task=TASK, seed=seed, realtime=False,
                                     tactile_noise=False, render={"width": 64, "height": 64},
                                     disturbance={"enabled": disturbed, "seed": 1}))


def _reached(sim: Simulation, side: str, target: np.ndarray) -> np.ndarray:
    """Where the IK solution for ``target`` puts the hand (position, m)."""
    q = sim.pin_configuration()
    q[sim.ik[side].qi] = sim.command_ee(side, target).q_arm
    return sim.ik[side].pose(q)[:3]


def test_a_hand_that_touches_is_not_disturbed():
    sim = _sim(True)
    window = sim.disturbances.windows["right"][0]
    while sim.time_ns / 1e9 < window.start_s + window.duration_s / 2:   # mid-window
        sim.step()
    target = sim.ee_pose("right")
    names, act = hand_joint_names("right"), sim._hand_act["right"]
    low, high = sim.model.actuator_ctrlrange[act].T
    sent = np.clip(np.full(len(names), 0.1), low, high)
    assert np.linalg.norm(_reached(sim, "right", target) - target[:3]) > 0.001
    sim.command_hand("right", names, sent)
    assert not np.allclose(sim.data.ctrl[act], sent)
    sim.data.sensordata[sim._taxel_adr["right"]] = 0.5        # the right hand now touches
    assert np.linalg.norm(_reached(sim, "right", target) - target[:3]) < 0.001
    sim.command_hand("right", names, sent)
    assert np.allclose(sim.data.ctrl[act], sent)


def test_a_disturbed_demonstration_succeeds_off_the_undisturbed_path():
    paths, sequences = [], []
    for disturbed in (False, True):
        sim = _sim(disturbed)
        expert = plan_episode(sim.task, 0, observe(sim, 0.0))
        path = []

        def act(obs, expert=expert, path=path):
            path.append(obs.state[7:10].copy())              # the right EE position
            return expert.action(obs)
        sequences.append(rollout(sim, act, 20.0, done=lambda e=expert: e.done).sequence)
        paths.append(np.array(path))
    assert sequences == ["111", "111"]
    n = min(map(len, paths))
    assert np.linalg.norm(paths[1][:n] - paths[0][:n], axis=1).max() > 0.003
