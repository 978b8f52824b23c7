"""Where a hand's fingertips are for given joint angles, in its hand-base frame (the contract's
end-effector frame), from the robot description through pinocchio: what the expert needs to
put a pinch, rather than the wrist, where an object is, and to keep the fingers off the table.

A pinch is taken between two fingertip pads, ``toward_tip`` metres from the pad centres toward
the fingertips (where small objects on a table are touched: the pad centres cannot come lower
than about 12 mm above the table, the last taxel rows about 8 mm).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from star_msgs_py import rotations
from star_msgs_py.contract import hand_frame, hand_joint_names
from star_msgs_py.robot_description import robot_model_path

from ..description.hand import load_hand_spec
from ..kinematics import RobotKinematics

FINGERS = ("thumb", "index", "middle", "ring", "little")


def frame_from_axes(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Rotation whose columns are ``first`` (normalized), ``second`` made orthogonal to it, and
    their cross product."""
    e1 = np.asarray(first, float) / np.linalg.norm(first)
    e2 = np.asarray(second, float) - np.dot(second, e1) * e1
    e2 /= np.linalg.norm(e2)
    return np.column_stack([e1, e2, np.cross(e1, e2)])


class HandGeometry:
    """Fingertip sites and distal phalanges of both hands relative to their hand base, for the
    10 actuated joints (passive joints follow their couplings of config/robot/hand.yaml)."""

    def __init__(self, kinematics: RobotKinematics | None = None):
        self.kin = kinematics or RobotKinematics(robot_model_path())
        self.data = self.kin.model.createData()
        self.spec = load_hand_spec()
        self.couplings = {p: (c["driver"], float(c["ratio"]))
                          for p, c in self.spec["passive"].items()}

    def _placements(self, side: str, hand: np.ndarray, names: list[str]) -> list[pin.SE3]:
        model = self.kin.model
        q = pin.neutral(model)
        angles = dict(zip(hand_joint_names(side), np.asarray(hand, dtype=float)))
        for passive, (driver, ratio) in self.couplings.items():
            angles[f"{side}_{passive}"] = ratio * angles[f"{side}_{driver}"]
        q[self.kin.q_index(list(angles))] = list(angles.values())
        pin.framesForwardKinematics(model, self.data, q)
        base = self.data.oMf[model.getFrameId(hand_frame(side), pin.BODY)]
        return [base.actInv(self.data.oMf[model.getFrameId(f"{side}_{n}")]) for n in names]

    def tips(self, side: str, hand: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Finger -> (position (3,), rotation (3, 3)) of its tip site in the hand-base frame;
        the site's x axis is the pad normal, z points along the finger."""
        frames = self._placements(side, hand, [f"{f}_tip" for f in FINGERS])
        return {f: (m.translation.copy(), m.rotation.copy()) for f, m in zip(FINGERS, frames)}

    def pinch(self, side: str, hand: np.ndarray, finger: str = "index",
              toward_tip: float = 0.006) -> tuple[np.ndarray, np.ndarray]:
        """(point (3,), unit axis thumb -> finger (3,)) of a thumb-``finger`` pinch in the hand
        frame: midway between the pads, ``toward_tip`` from their centres toward the tips."""
        tips = self.tips(side, hand)
        thumb, other = (tips[f][0] + toward_tip * tips[f][1][:, 2] for f in ("thumb", finger))
        axis = other - thumb
        return (thumb + other) / 2, axis / np.linalg.norm(axis)

    def pinch_rotation(self, side: str, hand: np.ndarray, axis: np.ndarray, approach: np.ndarray,
                       finger: str = "index", toward_tip: float = 0.006) -> np.ndarray:
        """Hand rotation in base_link that puts the pinch axis along ``axis`` and the direction
        from the pinch to the wrist (its part orthogonal to the axis) along ``approach``."""
        point, pinch_axis = self.pinch(side, hand, finger, toward_tip)
        return frame_from_axes(axis, approach) @ frame_from_axes(pinch_axis, -point).T

    def ee_for_pinch(self, side: str, hand: np.ndarray, rotation: np.ndarray, point: np.ndarray,
                     finger: str = "index", toward_tip: float = 0.006) -> np.ndarray:
        """The end-effector pose (7,) that puts the pinch of ``hand`` at ``point`` with the hand
        rotated by ``rotation`` (base_link)."""
        pinch, _ = self.pinch(side, hand, finger, toward_tip)
        return np.concatenate([np.asarray(point) - rotation @ pinch, rotations.from_matrix(rotation)])

    def distal_points(self, side: str, hand: np.ndarray, fingers=FINGERS) -> np.ndarray:
        """Points on the surface of the distal phalanges (box with a hemispherical tip, as
        hand.py builds them), (N, 3) in the hand frame: for clearance checks."""
        frames = self._placements(side, hand, [f"{f}_distal" for f in fingers])
        points = []
        for finger, frame in zip(fingers, frames):
            f = self.spec["thumb"] if finger == "thumb" else self.spec["fingers"][finger]
            t, w, length, pad = f["thickness"], f["width"], f["distal"], self.spec["pad_thickness"]
            r = min(t, w) / 2
            box = [[x, y, z] for x in (-t / 2, t / 2 + pad) for y in (-w / 2, w / 2)
                   for z in (0.0, length - r)]
            polar, azimuth = np.meshgrid(np.linspace(0, np.pi / 2, 7), np.linspace(0, 2 * np.pi, 13))
            cap = np.stack([r * np.sin(polar) * np.cos(azimuth), r * np.sin(polar) * np.sin(azimuth),
                            length - r + r * np.cos(polar)], axis=-1).reshape(-1, 3)
            local = np.vstack([box, cap])
            points.append(frame.translation + local @ frame.rotation.T)
        return np.vstack(points)

    def clearance_below_pinch(self, side: str, hand: np.ndarray, rotation: np.ndarray,
                              fingers=("thumb", "index"), finger: str = "index",
                              toward_tip: float = 0.006) -> float:
        """How far (m) the given fingers' distal phalanges reach below the pinch point when the
        hand is rotated by ``rotation``: the pinch cannot come closer than this to a table."""
        pinch, _ = self.pinch(side, hand, finger, toward_tip)
        points = (self.distal_points(side, hand, fingers) - pinch) @ rotation.T
        return float(-points[:, 2].min())
