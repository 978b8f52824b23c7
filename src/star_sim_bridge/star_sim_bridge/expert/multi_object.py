"""Multi-object grasping: each hand picks its two pieces of trash and drops them into the trash
can, both hands at once (one at a time over the can).

Every object is taken in the opposed thumb-index pinch (the pinch family of
config/experts/multi_object_grasping.yaml, opened to the object's width plus a margin), from
above: reach over the object, descend until the pinch point is at the configured height on the
object (and the fingertips clear the table), close by touch (:class:`~.grip.PinchGrip`), lift
to the carrying height, wait for the trash can to be free, carry the object over it, open, and
leave. Each object is one :class:`~.base.Attempts` (retried from where the object now is if the
lift or the drop fails); each hand plays its objects one after the other and both hands play
at the same time (:class:`Parallel`).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import SIDES
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError
from .grip import PinchGrip
from .hand_geometry import FINGERS, HandGeometry
from .script import Observation, Phase, Script
from .variation import Variation

UP = np.array([0.0, 0.0, 1.0])


class Parallel:
    """One expert per hand, played at the same time: each hand's part of the command (its EE
    pose and joints) comes from its own expert."""

    def __init__(self, experts: dict[str, Expert]):
        self.experts = experts

    @property
    def done(self) -> bool:
        return all(e.done for e in self.experts.values())

    @property
    def phase(self) -> str:
        return " | ".join(f"{side}: {e.phase}" for side, e in self.experts.items())

    def action(self, obs: Observation) -> np.ndarray:
        out = None
        for side, expert in self.experts.items():
            command = expert.action(obs)
            if out is None:
                out = command.copy()
            out[EE_SLICES[side]] = command[EE_SLICES[side]]
            out[HAND_SLICES[side]] = command[HAND_SLICES[side]]
        return out


class Sequence:
    """Experts one after the other: ``makers[i](obs, start)`` builds expert i when expert i-1 is
    done, from the observation then and the last command (64,) (the measured state for the
    first); holds the last command when all are done."""

    def __init__(self, makers: list[Callable[[Observation, np.ndarray], Expert]]):
        self.makers, self.index = makers, 0
        self.current: Expert | None = None
        self.command: np.ndarray | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.makers)

    @property
    def phase(self) -> str:
        return "done" if self.done or self.current is None else f"{self.index}: {self.current.phase}"

    def action(self, obs: Observation) -> np.ndarray:
        while not self.done:
            if self.current is None:
                start = obs.state if self.command is None else self.command.astype(np.float64)
                self.current = self.makers[self.index](obs, start)
            self.command = self.current.action(obs)
            if not self.current.done:
                break
            self.index, self.current = self.index + 1, None
        return self.command if self.command is not None else obs.state.astype(np.float32)


class CanLock:
    """The trash can is used by one hand at a time (the hands would collide over it)."""

    def __init__(self):
        self.owner: str | None = None

    def take(self, side: str) -> bool:
        if self.owner in (None, side):
            self.owner = side
        return self.owner == side

    def free(self, side: str) -> bool:
        if self.owner == side:
            self.owner = None
        return True


class PinchFamily:
    """The opposed thumb-index pinch as one closure parameter s (0 open .. 1 closed) between two
    hand configurations (10,), with the gap between the pads and the pinch point of each s."""

    def __init__(self, side: str, open_q, closed_q, geometry: HandGeometry, toward_tip: float):
        self.side, self.geometry, self.toward_tip = side, geometry, toward_tip
        self.open, self.closed = np.asarray(open_q, float), np.asarray(closed_q, float)
        self._s = np.linspace(0.0, 0.95, 40)
        self._gaps = np.array([self.gap(self.q(s)) for s in self._s])

    def q(self, s: float) -> np.ndarray:
        return self.open + s * (self.closed - self.open)

    def gap(self, q: np.ndarray) -> float:
        tips = self.geometry.tips(self.side, q)
        thumb, index = (tips[f][0] + self.toward_tip * tips[f][1][:, 2] for f in ("thumb", "index"))
        return float(np.linalg.norm(index - thumb))

    def s_for_gap(self, gap_m: float) -> float:
        """The closure whose pads stand ``gap_m`` apart (gaps fall as s rises)."""
        return float(np.interp(-gap_m, -self._gaps, self._s))


def _in_region(task: TaskSpec, region: str, position: np.ndarray) -> bool:
    spec = task.regions[region]
    center = np.array(spec.center) + [0.0, 0.0, float(task.table["height"])]
    return bool(np.all(np.abs(np.asarray(position[:3]) - center) <= np.array(spec.half_size)))


def _yaw_axis(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle), 0.0])


def _pinch_axis(obj: dict, pose: np.ndarray, nominal: float, variation: Variation) -> tuple[np.ndarray, float]:
    """(horizontal pinch axis thumb -> index, width across it) for an object: a round object is
    pinched along the nominal direction (varied), a box across the face pair whose normal is
    closest to it (the box's yaw is random)."""
    spread = np.radians(float(obj.get("axis_spread_deg", 0.0)))
    if "widths" not in obj:
        return _yaw_axis(nominal + variation.value(0.0, spread)), float(obj["width"])
    rot = rotations.to_matrix(pose[3:])
    best = None
    for k, width in enumerate(obj["widths"]):
        axis = rot[:, k].copy()
        axis[2] = 0.0
        axis /= np.linalg.norm(axis)
        for sign in (1.0, -1.0):
            cos = float(np.dot(sign * axis, _yaw_axis(nominal)))
            score = cos + float(obj.get("prefer", [0.0] * len(obj["widths"]))[k])
            if best is None or score > best[0]:
                best = (score, sign * axis, float(width))
    return best[1], best[2]


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    hands = cfg.get("hands") or {}
    if not hands or set(hands) - set(SIDES):
        raise NoExpertError(f"config/experts/{task.name}.yaml: hands must map {SIDES} to objects")
    lock = CanLock()
    experts = {side: Sequence([_object_maker(task, cfg, side, name, lock, variation, geometry)
                               for name in names])
               for side, names in hands.items()}
    return Parallel(experts)


def _object_maker(task: TaskSpec, cfg: dict, side: str, name: str, lock: CanLock,
                  variation: Variation, geometry: HandGeometry):
    """``(obs, start) -> Attempts`` that pick ``name`` with ``side`` and drop it in the can."""
    if name not in cfg["objects"]:
        raise NoExpertError(f"config/experts/{task.name}.yaml has no settings for {name!r}")
    obj = cfg["objects"][name]
    attempts = int(cfg.get("attempts", 2))

    def succeeded(obs: Observation) -> bool:
        return _in_region(task, cfg["container"], obs.objects[name])

    def make(obs: Observation, start: np.ndarray) -> Expert:
        first_start = start

        def attempt(obs_k: Observation, k: int, start_k: np.ndarray) -> Script:
            return _pick_and_drop(task, cfg, side, name, obj, lock, variation, geometry, obs_k,
                                  first_start if k == 0 else start_k)
        return Attempts(attempt, succeeded, attempts)
    return make


def _pick_and_drop(task: TaskSpec, cfg: dict, side: str, name: str, obj: dict, lock: CanLock,
                   variation: Variation, geometry: HandGeometry, obs: Observation,
                   start: np.ndarray) -> Script:
    lock.free(side)
    sign = 1.0 if side == "left" else -1.0            # config is written for the left hand
    top = float(task.table["height"])
    toward_tip = float(cfg["toward_tip"])
    family = PinchFamily(side, cfg["pinch"]["open"], cfg["pinch"]["closed"], geometry, toward_tip)
    pose = obs.objects[name]
    axis, width = _pinch_axis(obj, pose, sign * np.radians(float(cfg["axis_yaw_deg"])), variation)
    s_contact = family.s_for_gap(width)
    s_open = family.s_for_gap(width + 2 * float(cfg["open_margin"]))
    contact, open_q = family.q(s_contact), family.q(s_open)
    azimuth = sign * np.radians(float(cfg["approach_azimuth_deg"]) + variation.value(0.0, 10.0))
    elevation = np.radians(float(cfg["approach_elevation_deg"]) + variation.value(0.0, 5.0))
    approach = np.cos(elevation) * _yaw_axis(azimuth) + np.sin(elevation) * UP
    rotation = geometry.pinch_rotation(side, contact, axis, approach, "index", toward_tip)
    clearance = geometry.clearance_below_pinch(side, open_q, rotation, FINGERS, "index", toward_tip)
    point = np.array(pose[:3], dtype=float)
    point[:2] += variation.offset(float(obj.get("offset", 0.0)), 2)
    point[2] = top + float(obj["pinch_height"]) + variation.value(0.0, float(obj.get("height_spread", 0.0)))
    point[2] = max(point[2], top + clearance + float(cfg["table_clearance"]))

    def ee_at(p: np.ndarray) -> np.ndarray:
        return geometry.ee_for_pinch(side, contact, rotation, p, "index", toward_tip)

    grip = PinchGrip(side, open_q, family.closed, target_n=float(cfg["grip_n"]))
    ee, hand = f"{side}_ee", f"{side}_hand"
    d = {k: variation.duration(v) for k, v in cfg["phases"].items()}
    carry_z = top + float(obj["carry_height"])
    drop = np.array(cfg["drop"], dtype=float) * [1.0, sign, 1.0]
    drop[:2] += variation.offset(float(cfg["drop_spread"]), 2)
    drop[2] = carry_z
    lift = point + [0.0, 0.0, carry_z - point[2]]
    away = np.array(cfg["away"], dtype=float) * [1.0, sign, 1.0]
    away[2] = carry_z
    start_z = float(pose[2])

    def lifted(o: Observation) -> bool:
        return float(o.objects[name][2]) > start_z + 0.5 * (carry_z - point[2])

    def holding_over_can(o: Observation) -> bool:
        return float(o.objects[name][2]) > start_z + 0.02

    above = point + approach * float(cfg["approach_distance"])
    high = np.array([above[0], above[1], max(above[2], carry_z)])
    phases = [
        Phase("reach", d["reach"], {ee: ee_at(high), hand: open_q}),
        Phase("approach", d["approach"], {ee: ee_at(above)}),
        Phase("descend", d["descend"], {ee: ee_at(point)}),
        Phase("settle", d["settle"]),
        Phase("close", d["close"], react=grip.squeeze),
        Phase("lift", d["lift"], {ee: ee_at(lift)}, until=lifted, timeout_s=0.5, react=grip.squeeze),
        Phase("wait for the can", 0.0, until=lambda o: lock.take(side), timeout_s=30.0,
              react=grip.squeeze),
        Phase("carry", d["carry"], {ee: ee_at(drop)}, until=holding_over_can, timeout_s=0.3,
              react=grip.squeeze),
        Phase("release", d["release"], {hand: open_q}, react=grip.release),
        Phase("leave", d["leave"], {ee: ee_at(away)}),
        Phase("free the can", 0.0, until=lambda o: lock.free(side)),
    ]
    return Script(start, phases)
