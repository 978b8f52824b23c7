"""Play an expert against a :class:`Simulation` directly, without ROS: the same observations
and commands the expert node exchanges with the sim node, at the control rate, optionally with
the command timing a loaded machine gives (jitter). For tests and tuning; demonstrations for
training go through the nodes (``star-collect``)."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from star_msgs_py.contract import CONTROL_RATE_HZ, SIDES, hand_joint_names
from star_msgs_py.episode_codec import EpisodeStatus
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, pack

from ..simulator import Simulation
from .script import Observation


def measured_state(sim: Simulation) -> np.ndarray:
    """(64,) state as the contract streams give it: both EE poses and both hands' joints."""
    q, _ = sim.joint_state()
    index = {n: i for i, n in enumerate(sim.joint_names)}
    return pack(RobotVector(sim.ee_pose("left"), sim.ee_pose("right"),
                            *(q[[index[n] for n in hand_joint_names(s)]] for s in SIDES)))


def observe(sim: Simulation, time_s: float) -> Observation:
    """The expert's observation of the sim now (tactile of the last sensing step)."""
    names = [o["name"] for o in sim.task.objects]
    return Observation(time_s, measured_state(sim), {s: sim.tactile(s)[0] for s in SIDES},
                       dict(zip(names, sim.object_poses())))


def apply(sim: Simulation, action: np.ndarray) -> None:
    for side in SIDES:
        sim.command_ee(side, action[EE_SLICES[side]])
        sim.command_hand(side, hand_joint_names(side), action[HAND_SLICES[side]])


def rollout(sim: Simulation, act: Callable[[Observation], np.ndarray], seconds: float, *,
            jitter_rng: np.random.Generator | None = None,
            done: Callable[[], bool] | None = None) -> EpisodeStatus:
    """Step ``sim`` for ``seconds`` (or until ``done()``), commanding ``act(observation)`` every
    control period; with ``jitter_rng`` each period is 1, 2 or 3 nominal periods at random (the
    node timing of a loaded CPU). Returns the final episode status."""
    dt = sim.dt_ns / 1e9
    period = 1.0 / CONTROL_RATE_HZ
    steps, next_command, t = int(round(seconds / dt)), 0.0, 0.0
    sim.step(sense=True)
    for i in range(steps):
        t = i * dt
        if t + 1e-9 >= next_command:
            sim.detect()
            if done is not None and done():
                break
            apply(sim, act(observe(sim, t)))
            next_command += period * (jitter_rng.integers(1, 4) if jitter_rng is not None else 1)
        sim.step(sense=t + dt + 1e-9 >= next_command)
    sim.detect()
    return sim.episode_status()
