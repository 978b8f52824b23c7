"""Multi-object grasping: each hand collects its two pieces of trash and drops them into the
trash can, both hands at the same time (one at a time over the can: :class:`CanLock`).

Two grasps, with different finger groups (config/experts/multi_object_grasping.yaml):

- *pinch*: the opposed thumb-index pinch from above (the pinch family opened to the object's
  width plus a margin), the pinch point at a set height on the object with every fingertip
  clear of the table, closed by touch (:class:`~.grip.PinchGrip`).
- *wrap*: a side grasp of a standing can by its top: palm against it, thumb side up, fingers
  pitched down, the ring and little fingers curled round it. Thumb, index and the half-curled
  middle stay where they are, so an object they pinch is kept.

A hand configured ``together: [first, second]`` does what the paper describes: it pinches the
first object, keeps it while it wraps the second, carries both over the can and drops them one
by one (pinch, then wrap); the left hand does so with the paper ball and the can. A hand
configured ``objects: [...]`` picks them one after the other, each pinched, carried and
dropped (the right hand: the 16 mm bottle cap and 30 mm snack box are too low for the wrap).
Every object is then checked: one that is not in the can (a failed grasp, a slip) is picked
again alone. Each grasp is an :class:`~.base.Attempts`, retried from where the object lies.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import HAND_ACTUATED_JOINTS, SIDES
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError
from .grip import PinchGrip
from .hand_geometry import FINGERS, HandGeometry
from .script import Observation, Phase, Script
from .variation import Variation

UP = np.array([0.0, 0.0, 1.0])
WRAP_JOINTS = [8, 9]             # ring, little mcp (contract joint order)
Maker = Callable[[Observation, np.ndarray], Expert]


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

    def __init__(self, makers: list[Maker]):
        self.makers, self.index = makers, 0
        self.current: Expert | None = None
        self.command: np.ndarray | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.makers)

    @property
    def phase(self) -> str:
        if self.done or self.current is None:
            return "done"
        return f"{self.index}: {self.current.phase}"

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
    hand configurations (10,), with the gap between the pads of each s."""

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


class Context:
    """What every stage of one episode shares: task, configuration, geometry, the can's lock,
    the variation draws and each hand's pinch grip on the object it keeps."""

    def __init__(self, task: TaskSpec, cfg: dict, variation: Variation, geometry: HandGeometry):
        self.task, self.cfg, self.variation, self.geometry = task, cfg, variation, geometry
        self.top = float(task.table["height"])
        self.lock = CanLock()
        self.kept: dict[str, tuple[str, PinchGrip] | None] = {side: None for side in SIDES}
        self.d = {k: variation.duration(v) for k, v in cfg["phases"].items()}
        self.wrapped: dict[str, tuple] = {}

    def in_can(self, position: np.ndarray) -> bool:
        spec = self.task.regions[self.cfg["container"]]
        center = np.array(spec.center) + [0.0, 0.0, self.top]
        return bool(np.all(np.abs(np.asarray(position[:3]) - center) <= np.array(spec.half_size)))

    def mirrored(self, side: str, point) -> np.ndarray:
        """A configured left-hand point (base_link) for ``side`` (mirrored through x-z)."""
        return np.asarray(point, dtype=float) * [1.0, 1.0 if side == "left" else -1.0, 1.0]


def _yaw_axis(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle), 0.0])


def _about_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    return v / np.linalg.norm(v)


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    hands = cfg.get("hands") or {}
    if not hands or set(hands) - set(SIDES):
        raise NoExpertError(f"config/experts/{task.name}.yaml: hands must map {SIDES} to objects")
    ctx = Context(task, cfg, variation, geometry)
    experts = {}
    for side, hand_cfg in hands.items():
        together = list(hand_cfg.get("together") or [])
        alone = list(hand_cfg.get("objects") or [])
        for name in together + alone:
            if name not in cfg["objects"] or name not in first.objects:
                raise NoExpertError(f"config/experts/{task.name}.yaml: unknown object {name!r}")
        makers: list[Maker] = []
        if together:
            keep, wrap = together
            makers += [_pinch_stage(ctx, side, keep), _wrap_stage(ctx, side, wrap),
                       _dispose_stage(ctx, side, together)]
        makers += [_alone_stage(ctx, side, name) for name in together + alone]
        experts[side] = Sequence(makers)
    return Parallel(experts)


# -- grasps ------------------------------------------------------------------------------------
class Pinch:
    """Where and how one hand pinches one object, planned from its current pose."""

    def __init__(self, ctx: Context, side: str, name: str, obs: Observation):
        cfg, geometry, var = ctx.cfg, ctx.geometry, ctx.variation
        obj = cfg["objects"][name]
        sign = 1.0 if side == "left" else -1.0
        self.toward_tip = toward_tip = float(cfg["toward_tip"])
        ends = [np.array(cfg["pinch"][k], dtype=float) for k in ("open", "closed")]
        for joint, value in (obj.get("joints") or {}).items():   # e.g. a finger kept clear
            for q in ends:
                q[HAND_ACTUATED_JOINTS.index(joint)] = float(value)
        family = PinchFamily(side, *ends, geometry, toward_tip)
        pose = obs.objects[name]
        axis, width, height = self._axis(obj, pose, sign * np.radians(float(cfg["axis_yaw_deg"])),
                                         var, ctx.top)
        self.contact = family.q(family.s_for_gap(width))
        self.open_q = family.q(family.s_for_gap(width + 2 * float(cfg["open_margin"])))
        self.closed_q = family.closed
        azimuth = sign * np.radians(float(cfg["approach_azimuth_deg"]) + var.value(0.0, 10.0))
        elevation = np.radians(float(cfg["approach_elevation_deg"]) + var.value(0.0, 5.0))
        self.approach = np.cos(elevation) * _yaw_axis(azimuth) + np.sin(elevation) * UP
        self.rotation = geometry.pinch_rotation(side, self.contact, axis, self.approach, "index",
                                                toward_tip)
        clearance = geometry.clearance_below_pinch(side, self.open_q, self.rotation, FINGERS,
                                                   "index", toward_tip)
        point = np.array(pose[:3], dtype=float)
        point[:2] += var.offset(float(obj.get("offset", 0.0)), 2)
        point[2] = ctx.top + height + var.value(0.0, float(obj.get("height_spread", 0.0)))
        point[2] = max(point[2], ctx.top + clearance + float(cfg["table_clearance"]))
        self.point = point
        self.grip_n = var.value(float(cfg["grip_n"]), float(cfg["grip_spread"]))
        self.side, self.geometry = side, geometry
        self.start_z = float(pose[2])
        # carried with the pinch axis turned back to the nominal direction (about the vertical
        # through the pinch): a box's random yaw would otherwise put the can out of reach
        nominal = sign * np.radians(float(cfg["axis_yaw_deg"]))
        turn = np.arctan2(axis[1], axis[0]) - nominal
        turn = (turn + np.pi) % (2 * np.pi) - np.pi
        self.carry_rotation = _about_z(-turn) @ self.rotation

    @staticmethod
    def _axis(obj: dict, pose: np.ndarray, nominal: float, var: Variation, top: float):
        """(horizontal pinch axis thumb -> index, width across it, pinch height above the table):
        a round object is pinched along the nominal direction (varied), a lying cylinder across
        its axis at its centre, a box across the face pair whose normal is closest to nominal."""
        rot = rotations.to_matrix(pose[3:])
        if "widths" not in obj:
            spread = np.radians(float(obj.get("axis_spread_deg", 0.0)))
            axis = _yaw_axis(nominal + var.value(0.0, spread))
            if obj.get("cylinder") and abs(rot[2, 2]) < np.cos(np.radians(45.0)):
                lying = _horizontal(rot[:, 2])             # pinch across the axis of a fallen can
                axis = np.cross(UP, lying)
                axis *= np.sign(np.dot(axis, _yaw_axis(nominal))) or 1.0
                return axis, float(obj["width"]), float(pose[2]) - top
            return axis, float(obj["width"]), float(obj["pinch_height"])
        best = None
        for k, width in enumerate(obj["widths"]):
            if abs(rot[2, k]) > 0.7:                        # that axis stands up: no face pair
                continue
            axis = _horizontal(rot[:, k])
            for sign in (1.0, -1.0):
                score = float(np.dot(sign * axis, _yaw_axis(nominal))) + float(obj["prefer"][k])
                if best is None or score > best[0]:
                    best = (score, sign * axis, float(width))
        return best[1], best[2], float(obj["pinch_height"])

    def ee(self, point: np.ndarray) -> np.ndarray:
        """The EE pose that puts the pinch point at ``point``."""
        return self.geometry.ee_for_pinch(self.side, self.contact, self.rotation, point, "index",
                                          self.toward_tip)

    def ee_carry(self, point: np.ndarray) -> np.ndarray:
        """The same while carrying (pinch axis along the nominal direction)."""
        return self.geometry.ee_for_pinch(self.side, self.contact, self.carry_rotation, point,
                                          "index", self.toward_tip)


def _lifted(name: str, start_z: float, height: float):
    return lambda o: float(o.objects[name][2]) > start_z + height


def _pinch_phases(ctx: Context, side: str, name: str, pinch: Pinch, grip: PinchGrip,
                  carry_z: float) -> list[Phase]:
    """Reach high over the object, come down, pinch by touch, lift to ``carry_z``."""
    d, ee, hand = ctx.d, f"{side}_ee", f"{side}_hand"
    above = pinch.point + pinch.approach * float(ctx.cfg["approach_distance"])
    high = np.array([above[0], above[1], max(above[2], carry_z)])
    lift = np.array([pinch.point[0], pinch.point[1], carry_z])
    check = 0.5 * (carry_z - pinch.point[2])
    return [
        Phase("reach", d["reach"], {ee: pinch.ee(high), hand: pinch.open_q}),
        Phase("approach", d["approach"], {ee: pinch.ee(above)}),
        Phase("descend", d["descend"], {ee: pinch.ee(pinch.point)}),
        Phase("settle", d["settle"]),
        Phase("close", d["close"], react=grip.squeeze),
        Phase("lift", d["lift"], {ee: pinch.ee(lift)}, until=_lifted(name, pinch.start_z, check),
              timeout_s=0.5, react=grip.squeeze),
    ]


def _drop_phases(ctx: Context, side: str, name: str, ee_at, grip: PinchGrip, open_q,
                 carry_z: float) -> list[Phase]:
    """Wait for the can, carry the pinched object over it, open, leave, free the can."""
    d, ee, hand, cfg = ctx.d, f"{side}_ee", f"{side}_hand", ctx.cfg
    drop = ctx.mirrored(side, cfg["drop"])
    drop[:2] += ctx.variation.offset(float(cfg["drop_spread"]), 2)
    drop[2] = carry_z
    away = ctx.mirrored(side, cfg["away"])
    away[2] = carry_z
    return [
        Phase("wait for the can", 0.0, until=lambda o: ctx.lock.take(side), timeout_s=40.0,
              react=grip.squeeze),
        Phase("carry", d["carry"], {ee: ee_at(drop)}, react=grip.squeeze),
        Phase("release", d["release"], {hand: open_q}, react=grip.release),
        Phase("leave", d["leave"], {ee: ee_at(away)}),
        Phase("free the can", 0.0, until=lambda o: ctx.lock.free(side)),
    ]


def _alone_stage(ctx: Context, side: str, name: str) -> Maker:
    """Pick ``name`` alone in the pinch and drop it in the can, unless it is there already."""
    obj = ctx.cfg["objects"][name]

    def make(obs: Observation, start: np.ndarray) -> Expert:
        def attempt(o: Observation, k: int, start_k: np.ndarray) -> Script:
            ctx.lock.free(side)
            if ctx.in_can(o.objects[name]):
                return Script(start if k == 0 else start_k, [])
            pinch = Pinch(ctx, side, name, o)
            grip = PinchGrip(side, pinch.open_q, pinch.closed_q, target_n=pinch.grip_n)
            carry_z = ctx.top + float(obj["carry_height"])
            phases = _pinch_phases(ctx, side, name, pinch, grip, carry_z)
            phases += _drop_phases(ctx, side, name, pinch.ee_carry, grip, pinch.open_q, carry_z)
            return Script(start if k == 0 else start_k, phases)
        return Attempts(attempt, lambda o: ctx.in_can(o.objects[name]), int(ctx.cfg["attempts"]))
    return make


def _pinch_stage(ctx: Context, side: str, name: str) -> Maker:
    """Pinch ``name`` and lift it, to keep it while the other fingers grasp the next object."""
    obj = ctx.cfg["objects"][name]
    carry_z = ctx.top + float(obj["keep_height"])

    def make(obs: Observation, start: np.ndarray) -> Expert:
        start_z = float(obs.objects[name][2])

        def attempt(o: Observation, k: int, start_k: np.ndarray) -> Script:
            pinch = Pinch(ctx, side, name, o)
            grip = PinchGrip(side, pinch.open_q, pinch.closed_q, target_n=pinch.grip_n)
            ctx.kept[side] = (name, grip)
            phases = _pinch_phases(ctx, side, name, pinch, grip, carry_z)
            return Script(start if k == 0 else start_k, phases)

        def kept(o: Observation) -> bool:
            return float(o.objects[name][2]) > start_z + 0.03
        return _Keep(Attempts(attempt, kept, int(ctx.cfg["attempts"])), ctx, side, kept)
    return make


class _Keep:
    """An attempt loop whose object is only kept (for the later stages) if it ended lifted."""

    def __init__(self, inner: Attempts, ctx: Context, side: str, kept):
        self.inner, self.ctx, self.side, self.kept = inner, ctx, side, kept

    @property
    def done(self) -> bool:
        return self.inner.done

    @property
    def phase(self) -> str:
        return self.inner.phase

    def action(self, obs: Observation) -> np.ndarray:
        command = self.inner.action(obs)
        if self.inner.done and not self.kept(obs):
            self.ctx.kept[self.side] = None
        return command


def _keeping(ctx: Context, side: str, react=None):
    """A react that squeezes the kept object's pinch (thumb, index) while the wrap fingers
    (ring, little) follow the phase (and ``react``)."""
    kept = ctx.kept[side]

    def combined(obs: Observation, command: np.ndarray) -> np.ndarray:
        command = react(obs, command) if react is not None else command
        if kept is None:
            return command
        hand = HAND_SLICES[side]
        wrap = command[hand][WRAP_JOINTS].copy()
        out = kept[1].squeeze(obs, command)
        out[hand.start + np.array(WRAP_JOINTS)] = wrap
        return out
    return combined


def _wrap_frame(ctx: Context, side: str, yaw: float) -> np.ndarray:
    """Hand rotation of the side wrap: palm normal horizontal (configured for the left hand,
    turned by ``yaw``), thumb side up, fingers pitched down by ``pitch_deg`` (the far cans are
    out of the arm's reach with the fingers level)."""
    cfg = ctx.cfg["wrap"]
    normal = ctx.mirrored(side, cfg["palm_normal"])
    normal = _about_z(yaw) @ normal
    level = np.cross(normal, -UP if side == "left" else UP)   # hand y toward the thumb (right)
    pitch = np.radians(float(cfg["pitch_deg"]))
    fingers = np.cos(pitch) * level - np.sin(pitch) * UP
    return np.column_stack([normal, np.cross(fingers, normal), fingers])


def _wrap_stage(ctx: Context, side: str, name: str) -> Maker:
    """Wrap the ring and little fingers round the top of the standing object ``name`` (a can)
    against the palm, keeping the pinched object, and lift both a little."""
    cfg, obj = ctx.cfg["wrap"], ctx.cfg["objects"][name]
    sign = 1.0 if side == "left" else -1.0

    def make(obs: Observation, start: np.ndarray) -> Expert:
        start_z = float(obs.objects[name][2])

        def attempt(o: Observation, k: int, start_k: np.ndarray) -> Script:
            var, d, ee, hand = ctx.variation, ctx.d, f"{side}_ee", f"{side}_hand"
            pose = o.objects[name]
            yaw = np.radians(float(cfg["yaw_deg"]) + var.value(0.0, float(cfg["yaw_spread_deg"])))
            rotation = _wrap_frame(ctx, side, sign * yaw)
            quat = rotations.from_matrix(rotation)
            point = np.asarray(cfg["point"], dtype=float) * [1.0, -sign, 1.0]   # hand frame
            point = point + [0.0, 0.0, var.value(0.0, float(cfg["point_spread"]))]
            top = np.array([pose[0], pose[1], ctx.top + float(obj["height"])])
            top[2] += var.value(0.0, float(cfg["height_spread"]))

            def ee_at(p: np.ndarray) -> np.ndarray:
                return np.concatenate([p - rotation @ point, quat])
            out = rotation[:, 0] * -float(cfg["approach_distance"])
            hand_open = np.array(start[HAND_SLICES[side]], dtype=float)
            hand_open[WRAP_JOINTS] = cfg["open"]
            hand_closed = hand_open.copy()
            hand_closed[WRAP_JOINTS] = cfg["closed"]
            lifted = top + [0.0, 0.0, float(cfg["lift"])]
            pre = top + out + [0.0, 0.0, float(cfg["above"])]
            high = np.array([pre[0], pre[1], max(pre[2], float(o.state[EE_SLICES[side]][2]))])
            phases = [
                Phase("over the can", d["wrap_reach"], {ee: ee_at(high), hand: hand_open},
                      react=_keeping(ctx, side)),
                Phase("beside the can", d["approach"], {ee: ee_at(pre)}, react=_keeping(ctx, side)),
                Phase("to the can", d["wrap_approach"], {ee: ee_at(top)},
                      react=_keeping(ctx, side)),
                Phase("settle", d["settle"], react=_keeping(ctx, side)),
                Phase("wrap", d["wrap_close"], {hand: hand_closed}, react=_keeping(ctx, side)),
                Phase("lift both", d["lift"], {ee: ee_at(lifted)}, react=_keeping(ctx, side),
                      until=_lifted(name, start_z, 0.03), timeout_s=0.5),
            ]
            ctx.wrapped[side] = (quat, hand_open, hand_closed)
            return Script(start if k == 0 else start_k, phases)
        return Attempts(attempt, _lifted(name, start_z, 0.03), int(ctx.cfg["attempts"]))
    return make


def _dispose_stage(ctx: Context, side: str, names: list[str]) -> Maker:
    """Carry both objects over the can; open the pinch (first object), then the wrap (second)."""
    cfg = ctx.cfg

    def make(obs: Observation, start: np.ndarray) -> Expert:
        d, ee, hand = ctx.d, f"{side}_ee", f"{side}_hand"
        quat, hand_open, hand_closed = ctx.wrapped[side]
        # The carried objects move with the hand: put their (weighted) middle over the can's
        # centre, each object's bottom above its walls (ground truth of where they sit now).
        wrist = np.asarray(obs.state[EE_SLICES[side]][:3], dtype=float)
        above = ctx.top + float(cfg["carried_above"])
        carried = [n for n in names if float(obs.objects[n][2]) > above]
        weights = np.array([float(cfg["objects"][n]["drop_weight"]) for n in carried])
        offsets = np.array([obs.objects[n][:3] - wrist for n in carried]).reshape(-1, 3)
        spec = ctx.task.regions[cfg["container"]]
        target = np.array(spec.center[:2], dtype=float)
        target += ctx.variation.offset(float(cfg["drop_spread"]), 2)
        drop = wrist.copy()
        if carried:
            # turn the hand about the vertical so that the objects' middle lies toward the
            # robot's midline from the wrist (the can is out of reach the other way round)
            middle = weights @ offsets[:, :2] / weights.sum()
            heading = np.radians(float(cfg["drop_heading_deg"]) + ctx.variation.value(0.0, 8.0))
            heading = heading if side == "left" else -heading
            turn = _about_z(heading - np.arctan2(middle[1], middle[0]))
            quat = rotations.from_matrix(turn @ rotations.to_matrix(quat))
            offsets = offsets @ turn.T
            drop[:2] = target - turn[:2, :2] @ middle
            rim = ctx.top + 2 * float(spec.half_size[2])
            drop[2] = max(rim + float(cfg["objects"][n]["below_center"])
                          + float(cfg["rim_clearance"]) - offset[2]
                          for n, offset in zip(carried, offsets))
        away = ctx.mirrored(side, cfg["away"])
        away[2] = drop[2]
        # up to the carrying height on the way (the lifted can is out of the arm's reach
        # straight above where it stood, and its bottom must pass over the can's walls)
        rise = wrist + float(cfg["wrap"]["rise_fraction"]) * (drop - wrist)
        rise[2] = drop[2]

        def ee_at(p: np.ndarray) -> np.ndarray:
            return np.concatenate([p, quat])
        release_pinch = np.array(start[HAND_SLICES[side]], dtype=float)
        kept = ctx.kept[side]
        if kept is not None:
            release_pinch[:7] = kept[1].open[:7]
        release_pinch[WRAP_JOINTS] = hand_closed[WRAP_JOINTS]
        release_both = release_pinch.copy()
        release_both[WRAP_JOINTS] = hand_open[WRAP_JOINTS]
        phases = [
            Phase("wait for the can", 0.0, until=lambda o: ctx.lock.take(side), timeout_s=40.0,
                  react=_keeping(ctx, side)),
            Phase("raise both", d["raise"], {ee: ee_at(rise)}, react=_keeping(ctx, side)),
            Phase("carry both", d["carry"], {ee: ee_at(drop)}, react=_keeping(ctx, side)),
            Phase("drop the first", d["release"], {hand: release_pinch}),
            Phase("drop the second", d["release"], {hand: release_both}),
            Phase("leave", d["leave"], {ee: ee_at(away)}),
            Phase("free the can", 0.0, until=lambda o: ctx.lock.free(side)),
        ]
        return Script(start, phases)
    return make
