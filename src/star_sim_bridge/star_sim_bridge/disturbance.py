"""Tracking disturbances for demonstrations: states off the expert's path, labelled with the way
back (DART, Laskey et al. 2017).

A policy cloned from a few demonstrations drifts off their path in closed loop and has never
seen how to come back. With disturbances on, the sim sends each arm and hand, in short seeded
windows, a little off the commanded target (a smooth half-sine bump of a random EE offset and
rotation and random hand-joint offsets); the command topics, and so the recording, keep the
expert's own commands, which lead back from the disturbed state the robot reports. A hand that
touches something is never disturbed (a grasp or a roll is not shaken loose), so the
demonstration still succeeds. Off by default; ``star-collect --disturb`` turns it on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import HAND_ACTUATED_JOINTS, SIDES


@dataclass(frozen=True)
class DisturbanceSettings:
    """config/sim.yaml ``disturbance:``; lengths in m, angles in rad, times in s."""

    enabled: bool = False
    rate_hz: float = 0.6                          # windows per second per side (Poisson)
    duration_s: tuple[float, float] = (0.3, 0.8)  # a window's length, uniform in this range
    ee_m: float = 0.01                            # peak EE position offset (uniform in a ball)
    ee_rad: float = 0.05                          # peak EE rotation (uniform in a ball)
    hand_rad: float = 0.08                        # peak offset per hand joint (uniform)
    seed: int = 0                                 # with the episode seed: the draws


@dataclass(frozen=True)
class _Window:
    start_s: float
    duration_s: float
    ee: np.ndarray        # (6,) position offset (m), rotation vector (rad)
    hand: np.ndarray      # (10,) rad, contract joint order


class Disturbances:
    """The seeded windows of one episode, per side; queried by time since the episode start."""

    HORIZON_S = 600.0     # windows are drawn this far ahead (an episode is shorter)

    def __init__(self, settings: DisturbanceSettings, episode_seed: int):
        self.settings = settings
        rng = np.random.default_rng([int(episode_seed), int(settings.seed)])
        self.windows = {side: self._draw(rng) for side in SIDES}

    def _draw(self, rng: np.random.Generator) -> list[_Window]:
        s, windows, t = self.settings, [], 0.0
        if s.rate_hz <= 0:
            return windows
        while True:
            t += rng.exponential(1.0 / s.rate_hz)
            if t > self.HORIZON_S:
                return windows
            duration = rng.uniform(*s.duration_s)
            windows.append(_Window(t, duration, np.concatenate(
                [_in_ball(rng, s.ee_m), _in_ball(rng, s.ee_rad)]),
                rng.uniform(-s.hand_rad, s.hand_rad, len(HAND_ACTUATED_JOINTS))))
            t += duration                         # windows of one side never overlap

    def _bump(self, side: str, t_s: float) -> tuple[float, _Window | None]:
        for window in self.windows[side]:
            if window.start_s <= t_s < window.start_s + window.duration_s:
                return float(np.sin(np.pi * (t_s - window.start_s) / window.duration_s)), window
            if window.start_s > t_s:
                break
        return 0.0, None

    def ee_target(self, side: str, t_s: float, pose: np.ndarray) -> np.ndarray:
        """``pose`` (7,: position, quaternion x y z w) moved by the window active at ``t_s``."""
        weight, window = self._bump(side, t_s)
        if window is None:
            return pose
        out = np.array(pose, dtype=float)
        out[:3] += weight * window.ee[:3]
        out[3:] = rotations.multiply(rotations.from_rotation_vector(weight * window.ee[3:]), out[3:])
        return out

    def hand_offset(self, side: str, t_s: float) -> np.ndarray:
        """Offsets (rad) for the side's hand joints in contract order at ``t_s``."""
        weight, window = self._bump(side, t_s)
        return np.zeros(len(HAND_ACTUATED_JOINTS)) if window is None else weight * window.hand


def _in_ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction) or 1.0
    return radius * rng.uniform() ** (1.0 / 3.0) * direction
