"""Safety between the model and the robot: refuse bad chunks, limit every tick's motion.

* :func:`chunk_problem` rejects a chunk (the model's form) holding NaN/inf, non-zero padding,
  a (near) zero quaternion, or targets farther from the current state than the configured
  bounds (the model is then not producing actions of this robot: refuse and hold).
* :class:`StepLimiter` moves each command at most ``max_ee_step_m`` / ``max_ee_step_rad`` (EE,
  per arm) and ``max_joint_step_rad`` (each hand joint) away from the previous command per
  tick, and keeps hand joints inside the hand's joint ranges (config/robot/hand.yaml, the
  description the robot and the sim share); the first command after a reset starts from the
  measured state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import HAND_ACTUATED_JOINTS, SIDES, STATE_DIM
from star_msgs_py.vectors import ACTIVE_DIM, EE_SLICES, HAND_SLICES


@dataclass(frozen=True)
class SafetyLimits:
    max_ee_step_m: float = 0.02           # per tick (0.6 m/s at 30 Hz)
    max_ee_step_rad: float = 0.1          # per tick (~170 deg/s at 30 Hz)
    max_joint_step_rad: float = 0.15      # per tick and hand joint (4.5 rad/s at 30 Hz)
    max_chunk_offset_m: float = 1.0       # how far a chunk may reach from the current EE position
                                          # (what the step limit allows over a 50-step chunk)
    max_chunk_joint_offset_rad: float = 3.2


def chunk_problem(chunk: np.ndarray, state: np.ndarray, limits: SafetyLimits) -> str | None:
    """Why a chunk (H, 64) of targets as the model predicts them (star_msgs_py.vectors) must not
    be executed, or None if it may. Its reach is bounded from the current state (64,)."""
    r = np.asarray(chunk, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 64:
        return f"chunk has shape {r.shape}, expected (H, 64)"
    if not np.isfinite(r).all():
        return f"chunk holds NaN or inf ({int((~np.isfinite(r)).sum())} values)"
    if np.any(r[:, ACTIVE_DIM:] != 0.0):
        return "chunk has non-zero padding dims"
    for side in SIDES:
        if float(np.linalg.norm(r[:, EE_SLICES[side]][:, 3:], axis=1).min()) < 0.5:
            return f"{side} EE quaternion far from unit norm"
    offset = r - np.asarray(state, dtype=np.float64)
    for side in SIDES:
        reach = float(np.linalg.norm(offset[:, EE_SLICES[side]][:, :3], axis=1).max())
        if reach > limits.max_chunk_offset_m:
            return f"{side} EE offset {reach:.2f} m beyond {limits.max_chunk_offset_m} m"
        joints = float(np.abs(offset[:, HAND_SLICES[side]]).max())
        if joints > limits.max_chunk_joint_offset_rad:
            return f"{side} hand joint offset {joints:.2f} rad beyond {limits.max_chunk_joint_offset_rad}"
    return None


def hand_joint_bounds(actuated: dict[str, list[float]]) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) (64,) over the vector layout from a hand description's ``actuated`` ranges
    (both hands alike); every other dim is unbounded."""
    low, high = np.full(STATE_DIM, -np.inf), np.full(STATE_DIM, np.inf)
    missing = [j for j in HAND_ACTUATED_JOINTS if j not in actuated]
    if missing:
        raise ValueError(f"hand joint ranges lack {missing}")
    for side in SIDES:
        for k, joint in enumerate(HAND_ACTUATED_JOINTS):
            low[HAND_SLICES[side].start + k], high[HAND_SLICES[side].start + k] = actuated[joint]
    return low, high


class StepLimiter:
    """Limits how far consecutive commands (absolute, (64,)) may be apart, within ``bounds``."""

    def __init__(self, limits: SafetyLimits,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None):
        self.limits = limits
        self.bounds = bounds
        self.last: np.ndarray | None = None

    def reset(self, start: np.ndarray | None) -> None:
        """Next command is limited against ``start`` (the measured state), or not at all (None)."""
        self.last = None if start is None else np.asarray(start, dtype=np.float64).copy()

    def limit(self, target: np.ndarray) -> tuple[np.ndarray, bool]:
        """(the command to send, whether it had to be limited); remembers it."""
        target = np.asarray(target, dtype=np.float64)
        if self.bounds is not None:
            target = np.clip(target, *self.bounds)
        if self.last is None:
            self.last = target.copy()
            return target.astype(np.float32), False
        out, lim, limited = target.copy(), self.limits, False
        for side in SIDES:
            ee = EE_SLICES[side]
            p0, p1 = self.last[ee][:3], target[ee][:3]
            step = np.linalg.norm(p1 - p0)
            if step > lim.max_ee_step_m:
                out[ee.start:ee.start + 3] = p0 + (p1 - p0) * (lim.max_ee_step_m / step)
                limited = True
            q0, q1 = self.last[ee][3:], target[ee][3:]
            angle = float(rotations.angle_between(rotations.normalize(q0), rotations.normalize(q1)))
            if angle > lim.max_ee_step_rad:
                out[ee.start + 3:ee.stop] = rotations.slerp(q0, q1, lim.max_ee_step_rad / angle)
                limited = True
            hand = HAND_SLICES[side]
            delta = target[hand] - self.last[hand]
            if np.any(np.abs(delta) > lim.max_joint_step_rad):
                out[hand] = self.last[hand] + np.clip(delta, -lim.max_joint_step_rad,
                                                      lim.max_joint_step_rad)
                limited = True
        self.last = out
        return out.astype(np.float32), limited
