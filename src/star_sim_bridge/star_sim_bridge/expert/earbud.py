"""Earbud flipping: pinch the earbud across its length with the thumb and index pads, lift it
(grasp), set it back down a little along its axis from where it lay (so the scene does not look
as it did before the lift) and roll it over on the table on the pinch axle (rotate), roll on a
little past upside down (so a roll that slips still flips it), let go (release).

The pinch is an axle: the two pads hold the earbud's two round ends at a few taxel contacts near
the line through them, so it turns about that line against little friction torque (the spread
of those contacts, about 2 mN m per newton of grip measured, and the pads' torsional friction,
1 mm per newton each: enough to hold its orientation against gravity in the air) while every
other motion is held. Set down on the table
and carried along it perpendicular to the axle, the earbud rolls like a wheel: the table's
friction at its lowest point turns it in the hand (in-hand rotation against the environment).
About its long axis its cross-section is nearly round (25 x 23 mm), so it rolls at an almost
constant height. Two things bound the maneuver, both measured in the sim: the fingertips reach
~9 mm below the pads' contacts (the opposed pads meet at ~13 deg), so the pinch is taken 2 mm
above the earbud's centre, which puts the contacts at the pads' tips and leaves the fingertips
~4 mm above the table; and while the contacts slip about the axle, any load along the pads
slides the earbud up between them toward the palm, so the roll grips lightly (1 N) and presses
lightly (0.3 mm), deeper only while the earbud slides instead of turning.

What the expert senses: touch (the pinch closes until the weaker of the thumb and index pads
reads the target force, :class:`~.grip.PinchGrip`, and keeps that force while the earbud turns
between them), the measured hand (end-effector pose and finger joints: where the pinch is) and
the sim's ground truth of the earbud's pose: which way its long axis lies (the pinch axis), how
high its lowest point is (the roll keeps it pressed into the table from where the earbud really
is between the pads), which way it leans (the roll goes on that way), how fast it turns (the
press deepens while it does not) and when it has turned over (as far as a turn about this axle
can take it). A failed attempt is retried from where the earbud lies; an earbud that turned
over without being held is left alone. Configured in config/experts/earbud_flipping.yaml.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError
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


def horizontal(vector: np.ndarray) -> np.ndarray:
    """The unit vector along ``vector``'s horizontal part."""
    flat = np.array([vector[0], vector[1], 0.0])
    return flat / np.linalg.norm(flat)


class Planner:
    """The attempts of one episode: configuration, the episode's variation, hand geometry."""

    def __init__(self, task: TaskSpec, cfg: dict, variation: Variation, geometry: HandGeometry):
        self.cfg, self.geo = cfg, geometry
        self.side, self.name = cfg["hand"], cfg["object"]
        body = next((o for o in task.objects if o["name"] == self.name), None)
        if body is None:
            raise NoExpertError(f"task {task.name!r} has no object {self.name!r}")
        self.semi_axes = np.asarray(body["geoms"][0]["size"], dtype=float)   # the rounded body
        self.top = float(task.table["height"])
        self.open_q, self.closed_q = (np.asarray(cfg[k], dtype=float)
                                      for k in ("open_hand", "closed_hand"))
        self.grip_q = self.open_q + float(cfg["geometry_closure"]) * (self.closed_q - self.open_q)
        self.toward_tip = float(cfg["toward_tip"])
        vary = cfg["vary"]
        # per-episode variation, drawn once: where and how the hand pinches and rolls
        self.axis_yaw = np.radians(variation.value(0.0, vary["axis_yaw_deg"]))
        self.elevation = np.radians(variation.value(cfg["approach_elevation_deg"],
                                                    vary["approach_elevation_deg"]))
        self.offset = variation.offset(vary["pinch_offset_m"], dims=2)   # along the axle, across
        self.grip_n = variation.value(cfg["grip_n"], vary["grip_n"])
        self.roll_grip_n = variation.value(cfg["roll_grip_n"], vary["roll_grip_n"])
        self.lift = variation.value(cfg["lift_m"], vary["lift_m"])
        self.carry = variation.value(cfg["carry_m"], vary["carry_m"])
        self.press = variation.value(cfg["press_m"], vary["press_m"])
        self.speed = variation.value(cfg["roll_speed_m_s"], vary["roll_speed_m_s"])
        self.durations = {k: variation.duration(float(cfg[k])) for k in
                          ("t_reach", "t_descend", "t_close", "t_lift", "t_set_down", "t_release",
                           "t_retreat")}

    # -- geometry ------------------------------------------------------------------------------
    def pinch_rotation(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hand rotation, pinch axis): the pinch axis along the earbud's long axis (turned by
        this episode's variation), the wrist on the side nearest the configured approach yaw.
        Which side the thumb takes depends on the wrist's yaw (the arm reaches one below
        ``reach_gap_yaw_deg``, the other above it); a wrist yaw inside the gap, where the arm
        reaches neither well, turns the pinch axis off the long axis to the gap's nearer end."""
        axis = rotation_about(UP, self.axis_yaw) @ horizontal(rotations.to_matrix(pose[3:])[:, 0])
        wrist = np.cross(UP, axis)
        preferred = np.radians(float(self.cfg["approach_yaw_deg"]))
        if np.dot(wrist[:2], [np.cos(preferred), np.sin(preferred)]) < 0.0:
            wrist = -wrist
        yaw = np.degrees(np.arctan2(wrist[1], wrist[0])) % 360.0
        low, high = self.cfg["reach_gap_yaw_deg"]
        if low < yaw < high:
            shift = low - yaw if yaw - low < high - yaw else high - yaw
            wrist = rotation_about(UP, np.radians(shift)) @ wrist
            yaw += shift
        sign = 1.0 if yaw >= high else -1.0                 # thumb -> index: cross(up, wrist)
        axis = sign * np.cross(UP, wrist)
        approach = np.cos(self.elevation) * wrist + np.sin(self.elevation) * UP
        rotation = self.geo.pinch_rotation(self.side, self.grip_q, axis, approach,
                                           toward_tip=self.toward_tip)
        return rotation, axis

    def pinch_in_hand(self, hand: np.ndarray) -> np.ndarray:
        return self.geo.pinch(self.side, hand, toward_tip=self.toward_tip)[0]

    def ee_at(self, hand: np.ndarray, rotation: np.ndarray, point: np.ndarray) -> np.ndarray:
        """EE pose putting the pinch of ``hand`` (10,) at ``point``."""
        return self.geo.ee_for_pinch(self.side, hand, rotation, point, toward_tip=self.toward_tip)

    def pinch_now(self, obs: Observation) -> np.ndarray:
        """Where the pinch is, from the measured EE pose and finger joints."""
        pose = obs.state[EE_SLICES[self.side]]
        hand = obs.state[HAND_SLICES[self.side]]
        return pose[:3] + rotations.to_matrix(pose[3:]) @ self.pinch_in_hand(hand)

    def gap(self, obs: Observation) -> float:
        """Height of the earbud's lowest point above the table (negative: pressed into it)."""
        pose = obs.objects[self.name]
        return float(pose[2] - lowest_point_below(pose, self.semi_axes) - self.top)

    def floor(self, hand: np.ndarray, rotation: np.ndarray) -> float:
        """The lowest the pinch may go: the fingertips a margin above the table."""
        return self.top + float(self.cfg["table_clearance_m"]) + self.geo.clearance_below_pinch(
            self.side, hand, rotation, toward_tip=self.toward_tip)

    def flipped(self, obs: Observation) -> bool:
        return tilt_deg(obs.objects[self.name]) >= float(self.cfg["flipped_deg"])

    # -- the attempt ---------------------------------------------------------------------------
    def attempt(self, obs: Observation, k: int, start: np.ndarray) -> Script:
        cfg, d = self.cfg, self.durations
        ee, hand_key = f"{self.side}_ee", f"{self.side}_hand"
        pose = obs.objects[self.name]
        if self.flipped(obs):          # turned over without a roll: nothing honest left to do
            return Script(start, [])
        rotation, axis = self.pinch_rotation(pose)
        across = np.cross(axis, UP)
        pinch = pose[:3] + self.offset[0] * axis + self.offset[1] * across
        pinch[2] = max(pose[2] + float(cfg["pinch_dz_m"]), self.floor(self.open_q, rotation))
        grip = PinchGrip(self.side, self.open_q, self.closed_q, target_n=self.grip_n)

        def at(point: np.ndarray):
            return self.ee_at(grip.hand(), rotation, point)

        def holding_at(point: np.ndarray):
            """A react: squeeze by touch and keep the (moving) pinch at ``point``."""
            def react(o: Observation, command: np.ndarray) -> np.ndarray:
                command = grip.squeeze(o, command)
                command[EE_SLICES[self.side]] = at(point)
                return command
            return react

        def set_down(o: Observation) -> np.ndarray:
            """Lower the pinch until the earbud's lowest point is just pressed into the table."""
            point = self.pinch_now(o) - [0.0, 0.0, self.gap(o) + self.press]
            point[2] = max(point[2], self.floor(o.state[HAND_SLICES[self.side]], rotation))
            return self.ee_at(o.state[HAND_SLICES[self.side]], rotation, point)

        def retreat(o: Observation) -> np.ndarray:
            return self.ee_at(o.state[HAND_SLICES[self.side]], rotation,
                              self.pinch_now(o) + [0.0, 0.0, float(cfg["retreat_m"])])

        touching = lambda o: min(grip.forces(o)) >= 0.5 * grip.target_n   # noqa: E731
        roll = Roll(self, grip, rotation, axis)
        return Script(start, [
            Phase("reach", d["t_reach"], {hand_key: self.open_q, ee: at(pinch + [0.0, 0.0, 0.05])}),
            Phase("descend", d["t_descend"], {ee: at(pinch)}),
            Phase("close", d["t_close"], until=touching, timeout_s=1.5, react=holding_at(pinch)),
            Phase("lift", d["t_lift"], {ee: lambda o: at(pinch + [0.0, 0.0, self.lift]
                                                          + self.carry * axis)},
                  react=grip.squeeze),
            Phase("set down", d["t_set_down"], {ee: set_down}, react=grip.squeeze),
            Phase("roll", 0.0, until=roll.done, react=roll, must_hold=False,
                  timeout_s=float(cfg["roll_max_m"]) / self.speed + 1.0),
            Phase("release", d["t_release"], {hand_key: self.open_q}, react=grip.release),
            Phase("retreat", d["t_retreat"], {ee: retreat}),
        ])


class Roll:
    """A ``react`` that rolls the pinched earbud along the table: the pinch moves perpendicular
    to the axle, in the direction the earbud leans, at the planned speed, its height servoed so
    that the earbud's lowest point stays pressed into the table (from the earbud's ground truth
    and where the pinch is), never lower than the fingertips allow; the grip keeps its touch
    target. The press is closed on the turn: while the earbud turns slower than a rolling wheel
    would (it slides instead), the hand presses deeper, and eases off again once it rolls."""

    def __init__(self, planner: Planner, grip: PinchGrip, rotation: np.ndarray, axis: np.ndarray):
        self.p, self.grip, self.rotation, self.axis = planner, grip, rotation, axis
        self.start: np.ndarray | None = None
        self.t0 = self.t_last = 0.0
        self.z = 0.0
        self.extra = 0.0                              # press added while the roll stalls (m)
        self.turns: list[tuple[float, float]] = []    # (time, tilt) over the stall window
        self.direction = np.zeros(3)
        self.turned_over_s: float | None = None

    def _direction(self, pose: np.ndarray) -> np.ndarray:
        """Perpendicular to the axle, the way the earbud's top leans (or the configured way)."""
        across = np.cross(self.axis, UP)
        lean = float(np.dot(rotations.to_matrix(pose[3:])[:, 2], across))
        if abs(lean) < np.sin(np.radians(float(self.p.cfg["lean_deg"]))):
            lean = float(self.p.cfg["roll_default"])
        return across if lean > 0 else -across

    def done(self, obs: Observation) -> bool:
        """Turned over and rolled on ``overroll_m`` past it. Turned over: ``rolled_deg``, or as
        close to upside down as turning about this axle gets (``rolled_margin_deg`` short of it:
        rolling on would turn it back up). Rolling a little on past that keeps the earbud
        upside down and centres the stroke in the range that flips it, so a roll that slips
        (a policy cannot see the earbud's turn) still flips it."""
        if self.turned_over_s is None:
            pose = obs.objects[self.p.name]
            off_axle = np.degrees(np.arcsin(min(1.0, abs(float(
                np.dot(rotations.to_matrix(pose[3:])[:, 2], self.axis))))))
            goal = min(float(self.p.cfg["rolled_deg"]),
                       180.0 - off_axle - float(self.p.cfg["rolled_margin_deg"]))
            if tilt_deg(pose) < goal:
                return False
            self.turned_over_s = obs.time_s
        return obs.time_s - self.turned_over_s >= float(self.p.cfg["overroll_m"]) / self.p.speed

    def _adapt_press(self, time_s: float, tilt: float) -> None:
        """Deepen the press while the earbud turns slower than ``stall_fraction`` of a wheel
        rolling at the hand's speed (over ``stall_window_s``), ease it off while it turns."""
        cfg = self.p.cfg
        window = float(cfg["stall_window_s"])
        self.turns.append((time_s, tilt))
        while len(self.turns) > 2 and self.turns[1][0] <= time_s - window:
            self.turns.pop(0)
        dt, self.t_last = time_s - self.t_last, time_s
        then, before = self.turns[0]
        if time_s - then < 0.5 * window:
            return
        rate = np.radians(tilt - before) / (time_s - then)
        wheel = self.p.speed / float(self.p.semi_axes[1:].mean())
        if rate < float(cfg["stall_fraction"]) * wheel:
            self.extra = min(self.extra + float(cfg["press_rate_m_s"]) * dt,
                             float(cfg["press_max_m"]))
        else:
            self.extra = max(self.extra - float(cfg["press_rate_m_s"]) * dt, 0.0)

    def __call__(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        p = self.p
        pose = obs.objects[p.name]
        hand = obs.state[HAND_SLICES[p.side]]
        now = p.pinch_now(obs)
        if self.start is None:
            self.start, self.t0, self.t_last, self.z = now.copy(), obs.time_s, obs.time_s, now[2]
            self.direction = self._direction(pose)
            self.grip.target_n = p.roll_grip_n
        if self.turned_over_s is None:                    # past upside down it turns back up
            self._adapt_press(obs.time_s, tilt_deg(pose))
        travelled = min(p.speed * (obs.time_s - self.t0), float(p.cfg["roll_max_m"]))
        touch = now[2] - p.gap(obs)                        # pinch height where it just touches
        target = max(touch - p.press - self.extra, p.floor(hand, self.rotation))
        self.z += float(p.cfg["height_gain"]) * (target - self.z)
        point = self.start + travelled * self.direction
        point[2] = self.z
        out = np.array(command, dtype=np.float64)
        out[EE_SLICES[p.side]] = p.ee_at(hand, self.rotation, point)
        return self.grip.squeeze(obs, out)


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    planner = Planner(task, cfg, variation, geometry)
    return Attempts(planner.attempt, planner.flipped, int(cfg["attempts"]))
