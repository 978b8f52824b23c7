"""Where a hand's fingertips are for given joint angles, in its hand-base frame (the contract's
end-effector frame), from the robot description through pinocchio: what the expert needs to
put a pinch point, rather than the wrist, where an object is."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from star_msgs_py.contract import hand_frame, hand_joint_names
from star_msgs_py.robot_description import robot_model_path

from ..description.hand import load_hand_spec
from ..kinematics import RobotKinematics

FINGERS = ("thumb", "index", "middle", "ring", "little")


class HandGeometry:
    """Fingertip sites of both hands relative to their hand base, for the 10 actuated joints
    (passive joints follow their couplings of config/robot/hand.yaml)."""

    def __init__(self, kinematics: RobotKinematics | None = None):
        self.kin = kinematics or RobotKinematics(robot_model_path())
        self.data = self.kin.model.createData()
        self.couplings = {p: (c["driver"], float(c["ratio"]))
                          for p, c in load_hand_spec()["passive"].items()}

    def tips(self, side: str, hand: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Finger -> (position (3,), rotation (3, 3)) of its tip site in the hand-base frame;
        the site's x axis is the pad normal."""
        model = self.kin.model
        q = pin.neutral(model)
        angles = dict(zip(hand_joint_names(side), np.asarray(hand, dtype=float)))
        for passive, (driver, ratio) in self.couplings.items():
            angles[f"{side}_{passive}"] = ratio * angles[f"{side}_{driver}"]
        q[self.kin.q_index(list(angles))] = list(angles.values())
        pin.framesForwardKinematics(model, self.data, q)
        base = self.data.oMf[model.getFrameId(hand_frame(side), pin.BODY)]
        out = {}
        for finger in FINGERS:
            tip = base.actInv(self.data.oMf[model.getFrameId(f"{side}_{finger}_tip")])
            out[finger] = (tip.translation.copy(), tip.rotation.copy())
        return out

    def pinch(self, side: str, hand: np.ndarray, finger: str = "index") -> tuple[np.ndarray, np.ndarray]:
        """(midpoint (3,), unit axis thumb -> finger (3,)) of a thumb-``finger`` pinch, hand frame."""
        tips = self.tips(side, hand)
        thumb, other = tips["thumb"][0], tips[finger][0]
        axis = other - thumb
        return (thumb + other) / 2, axis / np.linalg.norm(axis)
