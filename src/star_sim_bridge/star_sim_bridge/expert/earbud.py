"""Earbud flipping: pinch the earbud across its middle with the thumb and index pads, lift it
(grasp), set it back down, and roll it over on the table like a wheel on its axle: the pinch
holds it at two points on its sides, so it turns freely about the pinch axis while the hand
moves along the table and the table's friction turns it (in-hand rotation against the
environment). The roll goes on until the earbud has turned over (ground truth from the sim);
then the fingers open (release). The pinch closes by touch (PinchGrip): the expert feels the
earbud between its pads, as the operator does. A failed attempt is retried from where the
earbud lies.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert
from .grip import PinchGrip
from .hand_geometry import HandGeometry
from .script import Observation, Phase, Script
from .variation import Variation

UP = np.array([0.0, 0.0, 1.0])


def tilt_deg(pose: np.ndarray) -> float:
    """How far the object's z axis has turned from straight up (0: as placed, 180: flipped)."""
    return float(np.degrees(np.arccos(np.clip(rotations.to_matrix(pose[3:])[2, 2], -1.0, 1.0))))


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about ``axis``."""
    x, y, z = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def lowest_point_below(pose: np.ndarray, semi_axes: np.ndarray) -> float:
    """How far an ellipsoid with these semi-axes, posed so, reaches below its centre."""
    down = rotations.to_matrix(pose[3:]).T @ -UP
    return float(np.sqrt(np.sum((down * semi_axes) ** 2)))


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    side, name = cfg["hand"], cfg["object"]
    ee, hand_key = f"{side}_ee", f"{side}_hand"
    top = float(task.table["height"])
    open_q, closed_q = (np.asarray(cfg[k], dtype=float) for k in ("open_hand", "closed_hand"))
    toward_tip = float(cfg["toward_tip"])
    body = next(o for o in task.objects if o["name"] == name)
    semi_axes = np.asarray(body["geoms"][0]["size"], dtype=float)   # the rounded body

    def attempt(obs: Observation, k: int, start: np.ndarray) -> Script:
        center = obs.objects[name][:3]
        yaw = np.radians(variation.value(cfg["approach_yaw_deg"], cfg["vary"]["approach_yaw_deg"]))
        toward_hand = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        elevation = np.radians(variation.value(cfg["approach_elevation_deg"],
                                               cfg["vary"]["approach_elevation_deg"]))
        approach = np.cos(elevation) * toward_hand + np.sin(elevation) * UP
        axis = np.cross(UP, toward_hand)
        current = rotations.to_matrix(start[EE_SLICES[side]][3:])
        rotation = max((geometry.pinch_rotation(side, open_q, s * axis, approach, toward_tip=toward_tip)
                        for s in (1.0, -1.0)), key=lambda r: np.trace(r.T @ current))   # the nearer
        clearance = geometry.clearance_below_pinch(side, open_q, rotation, toward_tip=toward_tip)
        pinch = center + variation.offset(cfg["vary"]["pinch_offset_m"]) * [1.0, 1.0, 0.0]
        pinch[2] = max(center[2], top + clearance + float(cfg["table_clearance_m"]))

        grip = PinchGrip(side, open_q, closed_q, target_n=float(cfg["grip_n"]))

        def at(point: np.ndarray) -> np.ndarray:
            """The EE pose putting the pinch of the hand as it is now closed at ``point``."""
            return geometry.ee_for_pinch(side, grip.hand(), rotation, point, toward_tip=toward_tip)

        def holding_at(point: np.ndarray):
            """A react: squeeze by touch and keep the (moving) pinch at ``point``."""
            def react(o: Observation, command: np.ndarray) -> np.ndarray:
                command = grip.squeeze(o, command)
                command[EE_SLICES[side]] = at(point)
                return command
            return react
        roll_dir = toward_hand if cfg.get("roll_toward_hand") else -toward_hand
        rolled = {"t0": None, "m": 0.0}
        speed, longest = float(cfg["roll_speed_m_s"]), float(cfg["roll_max_m"])
        down = pinch - [0.0, 0.0, float(cfg["press_m"])]

        lowest = top + clearance + 0.001

        def roll(o: Observation, command: np.ndarray) -> np.ndarray:
            """Move along the table, raising or lowering the hand so the earbud keeps touching it
            (its centre at the height its lowest point allows, from the ground truth)."""
            rolled["t0"] = o.time_s if rolled["t0"] is None else rolled["t0"]
            rolled["m"] = min(speed * (o.time_s - rolled["t0"]), longest)
            pose = o.objects[name]
            error = top + lowest_point_below(pose, semi_axes) - float(cfg["press_m"]) - pose[2]
            rolled["z"] = max(rolled.get("z", down[2]) + 0.3 * error, lowest)
            command = command.copy()
            point = down + rolled["m"] * roll_dir
            point[2] = rolled["z"]
            command[EE_SLICES[side]] = at(point)
            return grip.squeeze(o, command)

        turn = {"rotation": rotation, "point": None}

        def flipped(o: Observation) -> bool:
            return not cfg.get("turn", True) or tilt_deg(o.objects[name]) >= float(cfg["flipped_deg"])

        def firm(o: Observation, command: np.ndarray) -> np.ndarray:
            grip.target_n = float(cfg["carry_grip_n"])
            return grip.squeeze(o, command)

        def pinch_now(o: Observation) -> np.ndarray:
            """Where the pinch is, from the EE pose measured now."""
            pose = o.state[EE_SLICES[side]]
            point, _ = geometry.pinch(side, grip.hand(), toward_tip=toward_tip)
            return pose[:3] + rotations.to_matrix(pose[3:]) @ point

        def lifted_from(o: Observation) -> np.ndarray:
            turn["point"] = pinch_now(o) + [0.0, 0.0, float(cfg["turn_height_m"])]
            return geometry.ee_for_pinch(side, grip.hand(), rotation, turn["point"], toward_tip=toward_tip)

        def turned(o: Observation) -> np.ndarray:
            """Turn the hand about the roll's axis through the pinch, by what the roll left."""
            left = np.radians(180.0 + float(cfg["turn_margin_deg"]) - tilt_deg(o.objects[name]))
            turn["rotation"] = rotation_about(np.cross(UP, roll_dir), max(left, 0.0)) @ rotation
            return geometry.ee_for_pinch(side, grip.hand(), turn["rotation"], turn["point"],
                                         toward_tip=toward_tip)

        def placed(o: Observation) -> np.ndarray:
            """Lower until the earbud's face is just above the table."""
            pose = o.objects[name]
            gap = pose[2] - lowest_point_below(pose, semi_axes) - top - float(cfg["drop_m"])
            clearance = geometry.clearance_below_pinch(side, grip.hand(), turn["rotation"],
                                                       toward_tip=toward_tip)
            point = turn["point"] - [0.0, 0.0, min(gap, turn["point"][2] - top - clearance - 0.002)]
            turn["point"] = point
            return geometry.ee_for_pinch(side, grip.hand(), turn["rotation"], point, toward_tip=toward_tip)

        def up_from(o: Observation) -> np.ndarray:
            """Straight up from where the pinch is."""
            return geometry.ee_for_pinch(side, grip.hand(), turn["rotation"],
                                         pinch_now(o) + [0.0, 0.0, float(cfg["retreat_m"])],
                                         toward_tip=toward_tip)

        d = variation.duration
        touching = lambda o: min(grip.forces(o)) >= 0.5 * grip.target_n   # noqa: E731
        return Script(start, [
            Phase("reach", d(cfg["t_reach"]), {hand_key: open_q, ee: at(pinch + [0.0, 0.0, 0.05])}),
            Phase("descend", d(cfg["t_descend"]), {ee: at(pinch)}),
            Phase("close", d(cfg["t_close"]), until=touching, timeout_s=1.5,
                  react=holding_at(pinch)),
            Phase("lift", d(cfg["t_lift"]), {ee: lambda o: at(pinch + [0.0, 0.0, float(cfg["lift_m"])])},
                  react=grip.squeeze),
            Phase("set down", d(cfg["t_lift"]), {ee: lambda o: at(down)}, react=grip.squeeze),
            Phase("roll", 0.0, until=lambda o: tilt_deg(o.objects[name]) >= cfg["rolled_deg"],
                  timeout_s=longest / speed + 0.5, react=roll, must_hold=False),
            Phase("lift it", d(cfg["t_lift"]), {ee: lambda o: lifted_from(o)}, react=firm,
                  skip_if=flipped),
            Phase("turn it", d(cfg["t_turn"]), {ee: turned}, react=firm, skip_if=flipped),
            Phase("put it down", d(cfg["t_lift"]), {ee: placed}, react=firm, skip_if=flipped),
            Phase("release", d(cfg["t_release"]), {hand_key: open_q}, react=grip.release),
            Phase("retreat", d(cfg["t_retreat"]), {ee: lambda o: up_from(o)}),
        ])

    return Attempts(attempt, lambda o: tilt_deg(o.objects[name]) >= float(cfg["flipped_deg"]),
                    int(cfg["attempts"]))
