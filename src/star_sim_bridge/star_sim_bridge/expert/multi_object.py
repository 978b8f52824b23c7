"""Multi-object grasping (only the left hand's can so far): reach beside the object, move in,
settle, close, lift, carry it over the drop point, open, return. Side grasp configured in
config/experts/multi_object_grasping.yaml (``palm_normal``, ``finger_direction``, ``grasp_point`` in the hand frame)."""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import SIDES
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Expert, NoExpertError
from .hand_geometry import HandGeometry
from .script import Observation, Phase, Script
from .variation import Variation

_MIRROR = np.diag([1.0, -1.0, 1.0])   # left <-> right through the x-z plane of base_link


def _grasp_frame(cfg: dict, side: str) -> np.ndarray:
    """Hand rotation in base_link of the side grasp for ``side`` (config describes the left)."""
    normal = np.asarray(cfg["palm_normal"], dtype=float)
    fingers = np.asarray(cfg["finger_direction"], dtype=float)
    fingers = fingers - normal * np.dot(fingers, normal) / np.dot(normal, normal)
    x, z = normal / np.linalg.norm(normal), fingers / np.linalg.norm(fingers)
    rot = np.column_stack([x, np.cross(z, x), z])
    return _MIRROR @ rot @ _MIRROR if side == "right" else rot


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    top = float(task.table["height"])
    phases = {k: variation.duration(v) for k, v in cfg["phases"].items()}
    open_hand, closed = (np.asarray(cfg[k], dtype=float) for k in ("open_hand", "closed_hand"))
    steps = [Phase("open", 0.3, {f"{side}_hand": open_hand for side in SIDES})]
    hands = cfg.get("hands") or {}
    if not hands:
        raise NoExpertError(f"config/experts/{task.name}.yaml lists no hands")
    for side, hand_cfg in hands.items():
        if side not in SIDES:
            raise NoExpertError(f"expert hand {side!r} is not one of {SIDES}")
        mirror = _MIRROR if side == "right" else np.eye(3)
        rot = _grasp_frame(cfg, side)
        quat = rotations.from_matrix(rot)
        offset = rot @ mirror @ np.asarray(cfg["grasp_point"], dtype=float)
        position = first.objects[hand_cfg["object"]][:3]
        grasp = np.array([position[0], position[1], top + float(hand_cfg.get("grasp_height", 0.0))])
        grasp = grasp + variation.offset([0.004, 0.004, 0.0])

        def ee_at(point: np.ndarray) -> np.ndarray:
            return np.concatenate([point - offset, quat])

        approach = mirror @ np.asarray(cfg["approach_offset"], dtype=float)
        drop = np.asarray(hand_cfg["drop"], dtype=float)
        home = first.state[EE_SLICES[side]].copy()
        ee, hand = f"{side}_ee", f"{side}_hand"
        steps += [Phase("reach", phases["reach"], {ee: ee_at(grasp + approach), hand: open_hand}),
                  Phase("approach", phases["approach"], {ee: ee_at(grasp)}),
                  Phase("settle", phases["settle"]),
                  Phase("close", phases["close"], {hand: closed}),
                  Phase("lift", phases["lift"], {ee: ee_at(grasp + [0.0, 0.0, float(cfg["lift"])])}),
                  Phase("carry", phases["carry"], {ee: ee_at(drop)}),
                  Phase("release", phases["release"], {hand: open_hand}),
                  Phase("retreat", phases["retreat"], {ee: home, hand: open_hand})]
    start = first.state.copy()
    for side in SIDES:
        start[HAND_SLICES[side]] = first.state[HAND_SLICES[side]]
    return Script(start, steps)
