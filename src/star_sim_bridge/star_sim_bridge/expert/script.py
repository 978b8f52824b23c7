"""A scripted expert as a sequence of phases played against the measured robot (no ROS).

Each :class:`Phase` moves the commanded 64-dim absolute action from where the previous phase
left it to the phase's targets on a minimum-jerk profile (orientations by slerp) over
``duration_s``, then holds until its ``until`` condition on the observation holds (or
``timeout_s`` passes; a timed-out condition fails the script, so the expert never plays on
from a state it did not reach, unless the phase does not ``must_hold`` it); ``skip_if`` skips a
phase whose purpose an earlier one already achieved. A phase's ``react`` hook may change the command on every tick
from what the robot senses (e.g. tighten a grip until the fingertips feel the object).
Targets name parts of the action: ``<side>_ee`` (7,) pose in base_link, ``<side>_hand`` (10,);
a target may also be a function of the observation at the phase's start (a goal that depends
on where an earlier, sensed phase ended).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import HAND_ACTUATED_JOINTS, SIDES
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, check_vector

from ..description.hand import load_hand_spec


@cache
def _hand_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (rad) of a hand's 10 actuated joints, contract order."""
    actuated = load_hand_spec()["actuated"]
    low, high = np.array([actuated[j] for j in HAND_ACTUATED_JOINTS], float).T
    return low, high


def within_hand_limits(command: np.ndarray) -> np.ndarray:
    """``command`` (64,) with both hands' joints clipped into their ranges (a measured start
    lies a hair past a limit, a posture plus its variation beyond it: the sim would clamp and
    warn)."""
    out = np.asarray(command, dtype=np.float64).copy()
    for side in SIDES:
        out[HAND_SLICES[side]] = np.clip(out[HAND_SLICES[side]], *_hand_limits())
    return out


PARTS = {f"{side}_{part}": (EE_SLICES if part == "ee" else HAND_SLICES)[side]
         for side in SIDES for part in ("ee", "hand")}


@dataclass(frozen=True)
class Observation:
    """What the expert senses at one tick: time since the script started, the measured state
    (64,) (both EE poses, hand joints), each hand's taxel forces (268,) in newtons, and the sim's
    ground truth of the task objects, name -> (7,) pose in base_link (privileged: sim only)."""

    time_s: float
    state: np.ndarray
    tactile: dict[str, np.ndarray] = field(default_factory=dict)
    objects: dict[str, np.ndarray] = field(default_factory=dict)


Condition = Callable[[Observation], bool]
React = Callable[[Observation, np.ndarray], np.ndarray]
Target = np.ndarray | Callable[[Observation], np.ndarray]


@dataclass(frozen=True)
class Phase:
    name: str
    duration_s: float
    targets: dict[str, Target] = field(default_factory=dict)
    until: Condition | None = None
    timeout_s: float = 0.0
    react: React | None = None
    must_hold: bool = True        # False: after the timeout, go on without the condition
    skip_if: Condition | None = None   # checked when the phase would start: True skips it


def minimum_jerk(s: float) -> float:
    """0 -> 1 over s in [0, 1] with zero velocity and acceleration at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def blend(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Action ``a`` -> ``b`` at fraction ``s``: linear, EE quaternions by slerp."""
    out = a + s * (b - a)
    for side in SIDES:
        quat = slice(EE_SLICES[side].start + 3, EE_SLICES[side].stop)
        out[quat] = rotations.slerp(a[quat], b[quat], s)
    return out


# Fastest a phase's minimum-jerk move may go at its peak: below the policy node's step limits
# (0.6 m/s and 3 rad/s per arm at 30 Hz, control/safety.py), so that a demonstration's commands
# are ones the node executes unchanged (a faster expert move, replayed, was cut by the limits).
MAX_EE_SPEED_M_S = 0.45
MAX_EE_TURN_RAD_S = 2.0
_PEAK_SPEED = 1.875          # of a minimum-jerk move, in distance / duration


def move_duration(a: np.ndarray, b: np.ndarray) -> float:
    """Shortest duration (s) of a minimum-jerk move ``a`` -> ``b`` (64,) within the EE speed
    limits above."""
    longest = 0.0
    for side in SIDES:
        ee = EE_SLICES[side]
        distance = float(np.linalg.norm(b[ee][:3] - a[ee][:3]))
        turn = float(rotations.angle_between(rotations.normalize(a[ee][3:]),
                                             rotations.normalize(b[ee][3:])))
        longest = max(longest, distance / MAX_EE_SPEED_M_S, turn / MAX_EE_TURN_RAD_S)
    return _PEAK_SPEED * longest


class Script:
    """Plays phases from ``start`` (64,): call :meth:`action` once per control tick. A phase's
    move takes its ``duration_s``, or longer where that would exceed the EE speed limits."""

    def __init__(self, start: np.ndarray, phases: list[Phase]):
        unknown = {k for p in phases for k in p.targets} - set(PARTS)
        if unknown:
            raise ValueError(f"unknown script targets {sorted(unknown)}; known: {sorted(PARTS)}")
        self.phases = phases
        self.command = within_hand_limits(check_vector(start, what="script start"))
        self.index = 0
        self.failure: str | None = None
        self._from = self.command.copy()
        self._goal: np.ndarray | None = None       # set at the first observation
        self._duration = 0.0                        # of the current phase's move
        self._t0 = 0.0

    @property
    def done(self) -> bool:
        return self.index >= len(self.phases) or self.failure is not None

    @property
    def phase(self) -> str:
        return "done" if self.done else self.phases[self.index].name

    @property
    def nominal_duration_s(self) -> float:
        return sum(p.duration_s for p in self.phases)

    def _start_phase(self, obs: Observation) -> None:
        """Set the current phase's goal (its targets, else the command held) and duration."""
        goal = self.command.copy()
        if self.index < len(self.phases):
            phase = self.phases[self.index]
            for key, value in phase.targets.items():
                goal[PARTS[key]] = value(obs) if callable(value) else value
            self._duration = max(phase.duration_s, move_duration(self._from, goal))
        self._goal, self._t0 = goal, obs.time_s

    def action(self, obs: Observation) -> np.ndarray:
        """The command (64,) float32 for this tick; holds the last one once done."""
        if self._goal is None:
            self._start_phase(obs)
        while not self.done:
            phase = self.phases[self.index]
            elapsed = obs.time_s - self._t0
            self.command = blend(self._from, self._goal,
                                 minimum_jerk(elapsed / self._duration if self._duration > 0 else 1.0))
            if phase.react is not None:
                self.command = np.asarray(phase.react(obs, self.command), dtype=np.float64)
            moving = elapsed < self._duration
            if moving or (phase.until is not None and not phase.until(obs)):
                if not moving and elapsed > self._duration + phase.timeout_s:
                    if phase.must_hold:
                        self.failure = (f"phase {phase.name!r}: condition not met within "
                                        f"{phase.timeout_s:g} s")
                        break
                else:
                    break
            self.index += 1
            while (self.index < len(self.phases) and self.phases[self.index].skip_if is not None
                   and self.phases[self.index].skip_if(obs)):
                self.index += 1
            self._from = self.command.copy()
            self._start_phase(obs)
        self.command = within_hand_limits(self.command)
        return self.command.astype(np.float32)
