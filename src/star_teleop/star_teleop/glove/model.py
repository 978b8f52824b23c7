"""Skeleton-glove forward kinematics: encoder angles -> fingertip poses in the wrist frame.

The glove URDF (config/glove/) is loaded with pinocchio. Each fingertip frame is moved by a
per-finger offset (in the fingertip frame) and all positions are scaled about the wrist by a
per-hand factor: the paper adjusts the glove's fingertips to match the robot hand, so that the
operator's pinch lands where the robot's fingertips can meet.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from star_msgs_py.contract import SIDES, check_side
from star_msgs_py.errors import ShapeError, require_finite
from star_msgs_py.paths import config_path

from ..retarget.hand_kinematics import FINGERS


@dataclass(frozen=True)
class GloveConfig:
    """``config/teleop.yaml`` section ``glove``; ``{side}`` in names is replaced by the side."""

    urdf: str = "glove/skeleton_glove_{side}.urdf"
    wrist_link: str = "{side}_glove_wrist"
    tip_link: str = "{side}_glove_{finger}_tip"
    fingertip_offsets: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=lambda: {"left": 1.0, "right": 1.0})

    def __post_init__(self) -> None:
        unknown = set(self.fingertip_offsets) - set(FINGERS)
        if unknown:
            raise ValueError(f"glove fingertip_offsets name unknown fingers {sorted(unknown)}")
        for finger, offset in self.fingertip_offsets.items():
            if np.shape(offset) != (3,):
                raise ValueError(f"glove fingertip offset of {finger} must be [x, y, z] metres")
        for side in SIDES:
            if not self.scale.get(side, 1.0) > 0:
                raise ValueError(f"glove scale of the {side} hand must be > 0")


class GloveKinematics:
    """Fingertip positions (5, 3) and rotations (5, 3, 3) of one glove, wrist frame."""

    def __init__(self, side: str, config: GloveConfig = GloveConfig()):
        check_side(side)
        self.side = side
        self.urdf_path = config_path(config.urdf.format(side=side))
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self.data = self.model.createData()
        self.joint_names = [self.model.names[j] for j in range(1, self.model.njoints)]
        if any(self.model.nqs[j] != 1 for j in range(1, self.model.njoints)):
            raise ValueError(f"{self.urdf_path}: every glove joint must be a 1-DoF encoder")
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self._wrist = self._frame(config.wrist_link.format(side=side))
        self._tips = [self._frame(config.tip_link.format(side=side, finger=f)) for f in FINGERS]
        self.offsets = np.array([config.fingertip_offsets.get(f, (0.0, 0.0, 0.0)) for f in FINGERS],
                                dtype=np.float64)
        self.scale = float(config.scale.get(side, 1.0))

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def fingertips(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip poses for encoder ``angles`` (ordered as :attr:`joint_names`).

        Returns new arrays: positions (5, 3) in metres and rotations (5, 3, 3), both in the
        wrist frame, with the fingertip offsets and the hand scale applied.
        """
        q = np.asarray(angles, dtype=np.float64)
        if q.shape != (self.num_joints,):
            raise ShapeError(f"glove angles must have shape ({self.num_joints},), got {q.shape}")
        require_finite(q, "glove angles")
        pin.forwardKinematics(self.model, self.data, q)
        wrist_inv = pin.updateFramePlacement(self.model, self.data, self._wrist).inverse()
        poses = np.array([(wrist_inv * pin.updateFramePlacement(self.model, self.data, f)).homogeneous
                          for f in self._tips])
        rotations = poses[:, :3, :3]
        positions = poses[:, :3, 3] + np.einsum("fij,fj->fi", rotations, self.offsets)
        return self.scale * positions, rotations.copy()

    def _frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ValueError(f"{self.urdf_path} has no link {name!r}")
        return self.model.getFrameId(name)
