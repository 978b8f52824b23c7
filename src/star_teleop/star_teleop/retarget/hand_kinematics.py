"""Fingertip poses and Jacobians of one robot hand as functions of its 10 actuated joints.

The hand's MJCF (config/robot/star_hand_<side>.xml) is loaded with pinocchio; its 6 passive
joints follow the actuated ones through the MJCF's linear joint equalities, which pinocchio
does not carry over, so they are applied here: ``q_full = C q + c0`` and, by the chain rule,
``J = J_full C``. Everything is expressed in the hand base frame ``<side>_hand_base`` (the
standalone hand MJCF puts it at the world origin).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from star_msgs_py.contract import hand_frame, hand_joint_names
from star_msgs_py.robot_description import hand_model_path, joint_couplings

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
"""Finger order of every fingertip array in star_teleop (thumb first, as DexPilot's)."""


def fingertip_frame(side: str, finger: str) -> str:
    """Name of a robot fingertip site: z along the finger, x the pad normal."""
    return f"{side}_{finger}_tip"


class HandKinematics:
    """Forward kinematics and frame Jacobians of a hand's fingertips, actuated joints only.

    The returned arrays are internal buffers, overwritten by the next call (no per-call
    allocation in the retargeting loop); copy them to keep them.
    """

    def __init__(self, side: str, mjcf_path: str | Path | None = None):
        path = Path(mjcf_path) if mjcf_path is not None else hand_model_path(side)
        self.side = side
        self.model = pin.buildModelFromMJCF(str(path))
        self.data = self.model.createData()
        self.joint_names = hand_joint_names(side)
        self.coupling, self.coupling_offset = self._coupling_map(path)
        act_q = [self._q_index(name) for name in self.joint_names]
        self.lower = self.model.lowerPositionLimit[act_q].copy()
        self.upper = self.model.upperPositionLimit[act_q].copy()
        self.tip_frame_ids = [self._frame_id(fingertip_frame(side, f)) for f in FINGERS]
        self._check_base_frame()
        self._q_full = np.zeros(self.model.nq)
        self._poses = np.zeros((len(FINGERS), 4, 4))     # homogeneous fingertip poses
        self.positions = self._poses[:, :3, 3]           # views into _poses
        self.rotations = self._poses[:, :3, :3]
        self.linear_jacobians = np.zeros((len(FINGERS), 3, len(self.joint_names)))
        self.angular_jacobians = np.zeros((len(FINGERS), 3, len(self.joint_names)))
        self._moves = self._moving_joints(path)               # (5, 1, 10): joints moving tip f
        self._skew = np.zeros((len(FINGERS) * 3, 3))          # [p_f]x of each fingertip, stacked
        origins = 16 * np.arange(len(FINGERS))[:, None] + 4 * np.arange(3) + 3   # in _poses.flat
        self._skew_to, self._skew_from, self._skew_sign = cross_matrix_layout(origins)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def neutral(self) -> np.ndarray:
        """Middle of every actuated joint's range."""
        return 0.5 * (self.lower + self.upper)

    def full_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (all 16 joints) of actuated joint values ``q``."""
        np.matmul(self.coupling, q, out=self._q_full)
        self._q_full += self.coupling_offset
        return self._q_full

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip positions (5, 3) and rotations (5, 3, 3) in the hand base frame."""
        pin.forwardKinematics(self.model, self.data, self.full_configuration(q))
        for k, frame in enumerate(self.tip_frame_ids):
            self._poses[k] = pin.updateFramePlacement(self.model, self.data, frame).homogeneous
        return self.positions, self.rotations

    def forward_with_jacobians(self, q: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions, rotations and the fingertip Jacobians w.r.t. the actuated joints.

        ``linear`` (5, 3, 10) maps joint velocities to the fingertip origin's velocity and
        ``angular`` (5, 3, 10) to its angular velocity, both in the hand base frame (pinocchio's
        LOCAL_WORLD_ALIGNED), through the passive-joint coupling. They are formed from the one
        world Jacobian of ``computeJointJacobians`` for all five fingertips at once: the point
        velocity is ``v_O + w x p`` and each fingertip only moves with the joints supporting it.
        """
        pin.computeJointJacobians(self.model, self.data, self.full_configuration(q))
        for k, frame in enumerate(self.tip_frame_ids):
            self._poses[k] = pin.updateFramePlacement(self.model, self.data, frame).homogeneous
        actuated = self.data.J @ self.coupling                # (6, 10): spatial, world origin
        # point velocity v + w x p = v - [p]x w, for the five fingertips in one product
        self._skew.flat[self._skew_to] = self._skew_sign * self._poses.reshape(-1)[self._skew_from]
        lever = (self._skew @ actuated[3:]).reshape(len(FINGERS), 3, -1)
        np.subtract(actuated[:3], lever, out=self.linear_jacobians)
        self.linear_jacobians *= self._moves
        np.multiply(actuated[3:], self._moves, out=self.angular_jacobians)
        return self.positions, self.rotations, self.linear_jacobians, self.angular_jacobians

    def _coupling_map(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        coupling = np.zeros((self.model.nq, len(self.joint_names)))
        offset = np.zeros(self.model.nq)
        for col, name in enumerate(self.joint_names):
            coupling[self._q_index(name), col] = 1.0
        driven = set(self.joint_names)
        for c in joint_couplings(path):
            if c.driver not in self.joint_names:
                raise ValueError(f"{path}: passive joint {c.passive} is driven by {c.driver}, "
                                 f"which is not an actuated joint {self.joint_names}")
            row = self._q_index(c.passive)
            coupling[row, self.joint_names.index(c.driver)] = c.ratio
            offset[row] = c.offset
            driven.add(c.passive)
        free = [self.model.names[j] for j in range(1, self.model.njoints)
                if self.model.names[j] not in driven]
        if free:
            raise ValueError(f"{path}: joints {free} are neither actuated nor coupled")
        return coupling, offset

    def _q_index(self, joint: str) -> int:
        if not self.model.existJointName(joint):
            raise ValueError(f"hand model has no joint {joint!r}")
        joint_id = self.model.getJointId(joint)
        if (self.model.nqs[joint_id] != 1 or self.model.nvs[joint_id] != 1
                or self.model.idx_qs[joint_id] != self.model.idx_vs[joint_id]):
            raise ValueError(f"joint {joint!r} is not a 1-DoF joint with matching q/v index")
        return self.model.idx_qs[joint_id]

    def _moving_joints(self, path: Path) -> np.ndarray:
        """(5, 1, 10) mask of the actuated joints that move each fingertip. An actuated joint
        must drive joints that all support a fingertip or none do (true of any hand whose
        couplings stay within a finger); the Jacobians are then one product for all five."""
        masks = []
        for finger, frame in zip(FINGERS, self.tip_frame_ids):
            restricted = self._support_mask(frame)[:, None] * self.coupling
            moves = np.abs(restricted).sum(axis=0) > 0
            if not np.array_equal(restricted, self.coupling * moves):
                raise ValueError(f"{path}: an actuated joint drives joints both on and off the "
                                 f"{finger}'s chain; its fingertip Jacobian is not supported")
            masks.append(moves)
        return np.array(masks, dtype=float)[:, None, :]

    def _support_mask(self, frame: int) -> np.ndarray:
        mask = np.zeros(self.model.nv)
        for joint in self.model.supports[self.model.frames[frame].parentJoint]:
            if joint > 0:
                mask[self.model.idx_vs[joint]] = 1.0
        return mask

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ValueError(f"hand model has no frame {name!r}")
        return self.model.getFrameId(name)

    def _check_base_frame(self) -> None:
        base = self._frame_id(hand_frame(self.side))
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        if not self.data.oMf[base].isIdentity(1e-12):
            raise ValueError(f"{hand_frame(self.side)} is not at the model origin; fingertip "
                             "poses must be expressed in the hand base frame")


def cross_matrix_layout(sources: np.ndarray, block_diagonal: bool = False
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How to fill the cross-product matrices ``[p_k]x`` of k points into one array in a single
    indexed assignment: ``out.flat[to] = sign * values.flat[source]``, where ``sources`` (k, 3)
    are the flat indices of each point's coordinates in ``values``. The matrices are stacked
    into a (3k, 3) array, or placed on the diagonal of a (3k, 3k) one."""
    sources = np.asarray(sources).reshape(-1, 3)
    width = 3 * len(sources) if block_diagonal else 3
    entries = ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0),    # (row, column, coordinate,
               (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0))   #  sign) of [p]x
    layout = [((3 * k + row) * width + col + (3 * k if block_diagonal else 0), sources[k, coord], s)
              for k in range(len(sources)) for row, col, coord, s in entries]
    to, source, sign = np.array(layout, dtype=float).reshape(-1, 3).T
    return to.astype(int), source.astype(int), sign
