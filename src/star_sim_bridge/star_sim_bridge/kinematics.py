"""Arm inverse kinematics for ``ee_command``: damped least squares on pinocchio Jacobians of
the robot description, joint limits enforced, redundancy pulled toward a home posture.

Poses are ``[x, y, z, qx, qy, qz, qw]`` of the hand base frame in base_link (the contract's
end-effector frame). Only the 7 arm joints move; legs, waist and the other arm stay where
``q`` has them.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from star_msgs_py import rotations
from star_msgs_py.contract import BASE_FRAME, hand_frame

from .description.robot import arm_joint_names

OUT_OF_REACH_M = 0.005       # an IK result this far from its target counts as out of reach
OUT_OF_REACH_RAD = 0.05


@dataclass(frozen=True)
class IkParams:
    max_iterations: int = 60
    position_tolerance: float = 5e-4
    orientation_tolerance: float = 5e-3
    damping: float = 0.02
    orientation_weight: float = 0.3
    posture_gain: float = 0.05
    max_step: float = 0.2
    max_joint_speed: float = 2.5


@dataclass(frozen=True)
class IkResult:
    """Arm joint angles (7,) and how far their pose is from the target."""

    q_arm: np.ndarray
    position_error: float      # m
    orientation_error: float   # rad
    converged: bool

    @property
    def out_of_reach(self) -> bool:
        """The arm's limits keep it clearly short of the target (more than 5 mm or 0.05 rad)."""
        return self.position_error > OUT_OF_REACH_M or self.orientation_error > OUT_OF_REACH_RAD


class RobotKinematics:
    """The pinocchio model of config/robot/star_robot.xml, indexed by MuJoCo joint name."""

    def __init__(self, mjcf_path: str | Path):
        self.model = pin.buildModelFromMJCF(str(mjcf_path))
        self.base_frame = self.model.getFrameId(BASE_FRAME, pin.BODY)

    def q_index(self, joint_names: list[str]) -> np.ndarray:
        """Indices into pinocchio's q of the given (single-DoF) joints."""
        return np.array([self.model.idx_qs[self.model.getJointId(n)] for n in joint_names])

    def v_index(self, joint_names: list[str]) -> np.ndarray:
        return np.array([self.model.idx_vs[self.model.getJointId(n)] for n in joint_names])


class ArmIK:
    """Inverse kinematics of one arm on a :class:`RobotKinematics` model."""

    def __init__(self, kinematics: RobotKinematics, side: str, lower: np.ndarray,
                 upper: np.ndarray, home: np.ndarray, params: IkParams):
        self.kin = kinematics
        self.data = kinematics.model.createData()
        self.params = params
        names = arm_joint_names(side)
        self.qi = kinematics.q_index(names)
        self.vi = kinematics.v_index(names)
        self.hand = kinematics.model.getFrameId(hand_frame(side), pin.BODY)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.home = np.clip(np.asarray(home, float), self.lower, self.upper)

    def pose(self, q: np.ndarray) -> np.ndarray:
        """The hand base pose in base_link (7,) for full-robot configuration ``q``."""
        pin.framesForwardKinematics(self.kin.model, self.data, q)
        return self._relative_pose()

    def _relative_pose(self) -> np.ndarray:
        base = self.data.oMf[self.kin.base_frame]
        hand = base.actInv(self.data.oMf[self.hand])
        return np.concatenate([hand.translation, rotations.from_matrix(hand.rotation)])

    def solve(self, q: np.ndarray, target: np.ndarray, seed: np.ndarray | None = None) -> IkResult:
        """Arm angles reaching ``target`` (7,) from configuration ``q`` (pinocchio order).

        ``seed`` (7,) is where the search starts (e.g. the previous solution); the result is
        the closest the limited arm gets, ``converged`` saying whether it is within tolerance.
        """
        p = self.params
        q = np.array(q, dtype=float)
        if seed is not None:
            q[self.qi] = np.clip(seed, self.lower, self.upper)
        target_pos = np.asarray(target[:3], float)
        target_rot = rotations.to_matrix(rotations.normalize(target[3:]))
        weight = np.array([1.0, 1.0, 1.0] + [p.orientation_weight] * 3)
        for _ in range(p.max_iterations):
            error, base = self._error(q, target_pos, target_rot)
            if self._within_tolerance(error):
                break
            jac = pin.computeFrameJacobian(self.kin.model, self.data, q, self.hand,
                                           pin.LOCAL_WORLD_ALIGNED)[:, self.vi]
            rot_base = base.rotation.T
            jac = np.vstack([rot_base @ jac[:3], rot_base @ jac[3:]]) * weight[:, None]
            jjt = jac @ jac.T + p.damping ** 2 * np.eye(6)
            step = jac.T @ np.linalg.solve(jjt, error * weight)
            null = np.eye(len(self.qi)) - jac.T @ np.linalg.solve(jjt, jac)
            step += null @ (p.posture_gain * (self.home - q[self.qi]))
            norm = np.linalg.norm(step)
            if norm > p.max_step:
                step *= p.max_step / norm
            q[self.qi] = np.clip(q[self.qi] + step, self.lower, self.upper)
        else:
            error, _ = self._error(q, target_pos, target_rot)
        pos_err, rot_err = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
        return IkResult(q[self.qi].copy(), float(pos_err), float(rot_err),
                        self._within_tolerance(error))

    def _error(self, q: np.ndarray, target_pos: np.ndarray, target_rot: np.ndarray):
        """(6,) position + rotation-vector error in base_link, and the base placement."""
        pin.framesForwardKinematics(self.kin.model, self.data, q)
        base = self.data.oMf[self.kin.base_frame]
        hand = base.actInv(self.data.oMf[self.hand])
        return np.concatenate([target_pos - hand.translation,
                               pin.log3(target_rot @ hand.rotation.T)]), base

    def _within_tolerance(self, error: np.ndarray) -> bool:
        return bool(np.linalg.norm(error[:3]) <= self.params.position_tolerance
                    and np.linalg.norm(error[3:]) <= self.params.orientation_tolerance)
