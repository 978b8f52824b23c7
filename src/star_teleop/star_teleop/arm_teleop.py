"""Arm teleoperation core: wrist tracker pose -> end-effector command in the robot base frame.

A clutch makes engagement jump-free: when the arm becomes active, the tracker pose and the
current end-effector pose are captured, and from then on the end effector follows the
tracker's displacement from that capture (position delta scaled, rotation delta applied in
the base frame). While inactive the last command holds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.errors import ShapeError, require_finite

IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``a * b`` of 7-vectors ``[x, y, z, qx, qy, qz, qw]``."""
    position = a[:3] + rotations.rotate(a[3:], b[:3])
    return np.concatenate([position, rotations.canonical(rotations.multiply(a[3:], b[3:]))])


def checked_pose(pose, what: str) -> np.ndarray:
    """A (7,) float64 pose with a unit quaternion; NaN, a wrong shape or a zero quaternion raises."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (7,):
        raise ShapeError(f"{what} must be [x, y, z, qx, qy, qz, qw], got shape {pose.shape}")
    require_finite(pose, what)
    return np.concatenate([pose[:3], rotations.normalize(pose[3:], what=f"{what} quaternion")])


@dataclass(frozen=True)
class ArmConfig:
    """``config/teleop.yaml`` section ``arm``."""

    tracker_world_in_base: np.ndarray = field(default_factory=lambda: IDENTITY_POSE.copy())
    translation_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tracker_world_in_base",
                           checked_pose(self.tracker_world_in_base, "tracker_world_in_base"))
        if not self.translation_scale > 0:
            raise ValueError(f"translation_scale must be > 0, got {self.translation_scale}")


class ArmStatus(Enum):
    """What the last :meth:`ArmClutch.update` did."""

    IDLE = "no command yet"
    ENGAGED = "engaged: offset captured"
    FOLLOWING = "following the tracker"
    HOLDING = "holding the last command"
    WAITING = "active but tracker or end-effector pose missing"


class ArmClutch:
    """One arm's clutch; call :meth:`update` once per control step."""

    def __init__(self, config: ArmConfig = ArmConfig()):
        self.config = config
        self.engaged = False
        self.command: np.ndarray | None = None
        self.status = ArmStatus.IDLE
        self._tracker_at_engage = IDENTITY_POSE
        self._ee_at_engage = IDENTITY_POSE

    def tracker_in_base(self, tracker_world: np.ndarray) -> np.ndarray:
        """A tracker pose from the tracker world into the robot base frame (calibration)."""
        return compose(self.config.tracker_world_in_base, tracker_world)

    def update(self, active: bool, tracker_world: np.ndarray | None,
               ee_pose: np.ndarray | None) -> np.ndarray | None:
        """The end-effector command (7,) to send now, or None before the first engagement.

        ``tracker_world`` is the fresh tracker pose (None if stale), ``ee_pose`` the current
        end-effector pose in the base frame (None if unknown); they are needed to engage.
        """
        if not active:
            self.engaged = False
            return self._hold()
        if tracker_world is None:
            return self._hold() if self.engaged else self._wait()
        tracker = self.tracker_in_base(tracker_world)
        if not self.engaged:
            if ee_pose is None:
                return self._wait()
            self._tracker_at_engage, self._ee_at_engage = tracker, ee_pose.copy()
            self.engaged = True
            self.status = ArmStatus.ENGAGED
            self.command = ee_pose.copy()
            return self.command.copy()
        delta_rotation = rotations.multiply(tracker[3:], rotations.conjugate(self._tracker_at_engage[3:]))
        position = self._ee_at_engage[:3] + self.config.translation_scale * (
            tracker[:3] - self._tracker_at_engage[:3])
        orientation = rotations.canonical(rotations.normalize(
            rotations.multiply(delta_rotation, self._ee_at_engage[3:])))
        self.command = np.concatenate([position, orientation])
        self.status = ArmStatus.FOLLOWING
        return self.command.copy()

    def _hold(self) -> np.ndarray | None:
        self.status = ArmStatus.HOLDING if self.command is not None else ArmStatus.IDLE
        return None if self.command is None else self.command.copy()

    def _wait(self) -> np.ndarray | None:
        self.status = ArmStatus.WAITING
        return None if self.command is None else self.command.copy()
