"""Postcard retrieval: the right hand slides the card over the table's front edge, the left hand
pinches the overhang and drops the card into the box (a hand-over: the card starts on the right,
the box stands on the left, out of the right arm's reach).

Slide: the right hand's straight fingers, pitched down, press on the card's centre (touch
keeps the press at a few newtons) and drag it toward the robot until its centre is a few
centimetres inside the edge; the card slips a little under the fingers, so the drag is
repeated from where the card really is (ground truth) until it is at the goal. Grasp: the
left hand comes from in front at the card's height with thumb and index open, thumb above the
card and index below it, ahead of the edge (the index tip cannot go under the table top), and
closes by touch (:class:`~.grip.PinchGrip`); it lifts the card, which hangs a little from the
pinch. Place: the card's centre is carried over the box, its lowest point a few centimetres
above the rim, and the hand opens. Every goal is computed from the card's measured pose when
its phase starts, and a failed attempt is retried from what the scene is then (slide again if
the card lies without overhang, grasp again if it overhangs). Configured in
config/experts/postcard_retrieval.yaml.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.taxels import default_layout
from star_msgs_py.vectors import EE_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError
from .grip import PinchGrip
from .hand_geometry import HandGeometry
from .script import Observation, Phase, Script
from .variation import Variation

CARD = "postcard"
PRESS_FINGERS = ("index", "middle", "ring", "little")


def press_rotation(pitch: float, yaw: float) -> np.ndarray:
    """Hand rotation (base_link) with the palm down, the fingers pointing along ``yaw`` and
    pitched ``pitch`` rad below the horizontal."""
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.column_stack([[-sp * cy, -sp * sy, -cp], [-sy, cy, 0.0], [cp * cy, cp * sy, -sp]])


class Card:
    """The card as a rectangle on the table (half extents from the task file) at a pose (7,)."""

    def __init__(self, task: TaskSpec):
        spec = next((o for o in task.objects if o["name"] == CARD), None)
        if spec is None:
            raise NoExpertError(f"task {task.name!r} has no object {CARD!r}")
        self.half = np.asarray(spec["geoms"][0]["size"], dtype=float)

    @staticmethod
    def yaw(pose: np.ndarray) -> float:
        rot = rotations.to_matrix(pose[3:])
        return float(np.arctan2(rot[1, 0], rot[0, 0]))

    def near_x(self, pose: np.ndarray, y: float) -> float:
        """Smallest x of the card along the line at ``y`` (inf where the line misses it)."""
        yaw = self.yaw(pose)
        c, s, dy = np.cos(yaw), np.sin(yaw), y - pose[1]
        low, high = -np.inf, np.inf
        # local u = c dx + s dy, v = -s dx + c dy, |u| <= a, |v| <= b: intervals of dx
        for gain, rest, half in ((c, s * dy, self.half[0]), (-s, c * dy, self.half[1])):
            if abs(gain) < 1e-9:
                if abs(rest) > half:
                    return np.inf
                continue
            a, b = sorted(((-half - rest) / gain, (half - rest) / gain))
            low, high = max(low, a), min(high, b)
        return float(pose[0] + low) if low <= high else np.inf

    def corners_xy(self, pose: np.ndarray) -> np.ndarray:
        """(4, 2) corners of the card's outline on the table."""
        signs = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]], dtype=float)
        rot = rotations.to_matrix(pose[3:])[:2, :2]
        return pose[:2] + (signs * self.half[:2]) @ rot.T

    def lowest_point(self, pose: np.ndarray) -> np.ndarray:
        """The card's lowest corner (3,)."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners = pose[:3] + (signs * self.half) @ rotations.to_matrix(pose[3:]).T
        return corners[np.argmin(corners[:, 2])]

    def lowest_z(self, pose: np.ndarray) -> float:
        return float(self.lowest_point(pose)[2])


class Press:
    """A ``react`` that keeps the sliding fingers' press near ``target_n`` by moving the hand
    up or down (at most ``limit_m`` from the planned height), on the touch of its fingers."""

    def __init__(self, side: str, target_n: float, gain: float, step: float, limit_m: float):
        layout = default_layout()
        self.side, self.target_n, self.gain, self.step, self.limit = side, target_n, gain, step, limit_m
        self.regions = [layout.region_slice(f"{f}_{part}") for f in PRESS_FINGERS
                        for part in ("distal", "middle")]
        self.dz = 0.0

    def force(self, obs: Observation) -> float:
        taxels = obs.tactile.get(self.side)
        return 0.0 if taxels is None else float(sum(taxels[r].sum() for r in self.regions))

    def react(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        change = np.clip(self.gain * (self.force(obs) - self.target_n), -self.step, self.step)
        self.dz = float(np.clip(self.dz + change, -self.limit, self.limit))
        out = np.array(command, dtype=np.float64)
        out[EE_SLICES[self.side].start + 2] += self.dz
        return out


class Planner:
    """Builds the attempts' scripts for one episode (configuration, variation, geometry)."""

    def __init__(self, task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
                 geometry: HandGeometry):
        self.task, self.cfg, self.var, self.geo = task, cfg, variation, geometry
        self.card = Card(task)
        self.top = float(task.table["height"])
        cx, hx = float(task.table["center"][0]), float(task.table["half_size"][0])
        self.edge_x = cx - hx                      # the table's front edge (toward the robot)
        box = cfg["place"]["box"]
        if box not in task.regions:
            raise NoExpertError(f"task {task.name!r} has no region {box!r}")
        self.box = task.regions[box]
        self.home = {side: first.state[EE_SLICES[side]].copy() for side in ("left", "right")}
        s, g = cfg["slide"], cfg["grasp"]
        self.slide_side, self.grasp_side = s["hand"], g["hand"]
        if self.slide_side == self.grasp_side:
            raise NoExpertError("postcard expert: slide and grasp hands must differ")
        # per-episode variation, drawn once
        self.press_offset = np.asarray(s["press_point"], float) + variation.offset(s["press_offset"], dims=2)
        self.press_yaw = variation.value(float(s["yaw"]), s["yaw_spread"])
        self.goal = np.asarray(s["goal"], float) + variation.offset(s["goal_spread"], dims=2)
        self.pinch_dy = variation.value(0.0, g["pinch_y_spread"])
        self.pinch_dx = variation.value(0.0, g["pinch_x_spread"])
        self.approach_y = variation.value(float(g["approach"][1]), g["approach_spread"])
        self.drop = variation.offset(cfg["place"]["drop_spread"], dims=2)
        self.target_n = variation.value(float(g["target_n"]), g["target_spread"])
        self.durations = {k: variation.duration(v) for k, v in cfg["phases"].items()}
        # press geometry: fingertip centroid and the fingers' lowest point, in the hand frame
        self.posture = np.asarray(s["posture"], float)
        tips = geometry.tips(self.slide_side, self.posture)
        self.tip_mid = np.mean([tips[f][0] for f in PRESS_FINGERS[:3]], axis=0)
        points = geometry.distal_points(self.slide_side, self.posture, PRESS_FINGERS)
        self.press_rot = press_rotation(float(s["pitch"]), self.press_yaw)
        self.tip_low = float((points @ self.press_rot.T)[:, 2].min())
        # pinch geometry: thumb above the card, index below, wrist toward the robot
        self.open_q = np.asarray(g["open"], float)
        self.closed_q = np.asarray(g["closed"], float)
        self.grip_q = self.open_q + float(g["geometry_closure"]) * (self.closed_q - self.open_q)
        approach = np.array([float(g["approach"][0]), self.approach_y, 0.0])
        self.pinch_rot = geometry.pinch_rotation(self.grasp_side, self.grip_q,
                                                 np.array([0.0, 0.0, -1.0]), approach)
        self.nominal_rot = geometry.pinch_rotation(self.grasp_side, self.grip_q,
                                                   np.array([0.0, 0.0, -1.0]),
                                                   np.array([-1.0, 0.0, 0.0]))
        self.pinch_x = self.edge_x - float(g["edge_clearance"]) + self.pinch_dx
        self.pinch_in_hand = geometry.pinch(self.grasp_side, self.grip_q)[0]
        self.turn_limits = np.asarray(cfg["place"]["turn"], float)     # hand yaw, absolute
        self._pinch: np.ndarray | None = None

    # -- poses ---------------------------------------------------------------------------------
    def press_ee(self, xy: np.ndarray, z_low: float) -> np.ndarray:
        """EE pose that puts the fingertip centroid over ``xy`` and the fingers' lowest point at
        height ``z_low``."""
        off = self.press_rot @ self.tip_mid
        return np.concatenate([[xy[0] - off[0], xy[1] - off[1], z_low - self.tip_low],
                               rotations.from_matrix(self.press_rot)])

    def hand_yaw(self, rot: np.ndarray) -> float:
        """How far (rad, about the vertical) the hand is turned from the grasp's nominal
        rotation (approach straight toward the robot)."""
        def azimuth(r: np.ndarray) -> float:
            return float(np.arctan2(r[1, 2], r[0, 2]))
        turn = azimuth(rot) - azimuth(self.nominal_rot)
        return float((turn + np.pi) % (2 * np.pi) - np.pi)

    def pinch_ee(self, point: np.ndarray) -> np.ndarray:
        return self.geo.ee_for_pinch(self.grasp_side, self.grip_q, self.pinch_rot, point)

    def card_top(self, obs: Observation) -> float:
        return float(obs.objects[CARD][2] + self.card.half[2])

    def overhangs(self, obs: Observation) -> bool:
        """The card lies at the edge with enough of it beyond the pinch point to be pinched."""
        pose = obs.objects[CARD]
        return (abs(pose[2] - (self.top + self.card.half[2])) < 0.01 and
                self.card.near_x(pose, pose[1] + self.pinch_dy)
                <= self.pinch_x - float(self.cfg["grasp"]["min_overhang"]))

    def over_box(self, obs: Observation) -> bool:
        """The card's centre is above the box's floor (in it, or on its way in)."""
        offset = np.abs(obs.objects[CARD][:2] - np.asarray(self.box.center[:2]))
        return bool(np.all(offset <= np.asarray(self.box.half_size[:2])))

    def in_box(self, obs: Observation) -> bool:
        centre = np.asarray(self.box.center) + [0.0, 0.0, self.top]
        return bool(np.all(np.abs(obs.objects[CARD][:3] - centre) <= np.asarray(self.box.half_size)))

    # -- phases --------------------------------------------------------------------------------
    def slide(self, obs: Observation) -> list[Phase]:
        s, d = self.cfg["slide"], self.durations
        ee, hand = f"{self.slide_side}_ee", f"{self.slide_side}_hand"
        press = Press(self.slide_side, float(s["target_n"]), float(s["gain"]),
                      float(s["step"]), float(s["limit"]))
        depth = float(s["depth"])
        start = obs.objects[CARD][:2] + self.press_offset
        top = self.card_top(obs)

        pressed = {"xy": start}       # where the fingers were last sent

        def drag(o: Observation) -> np.ndarray:
            """Move the fingers on by what the card still lacks to the goal."""
            pressed["xy"] = pressed["xy"] + self.goal - o.objects[CARD][:2]
            return self.press_ee(pressed["xy"], top - depth)

        def lift(o: Observation) -> np.ndarray:
            pose = o.state[EE_SLICES[self.slide_side]].copy()
            pose[2] += float(s["lift"])
            return np.concatenate([pose[:3], rotations.from_matrix(self.press_rot)])

        phases = [Phase("reach", d["reach"], {ee: self.press_ee(start, top + float(s["hover"])),
                                              hand: self.posture}),
                  Phase("press", d["press"], {ee: self.press_ee(start, top - depth)},
                        react=press.react),
                  Phase("slide", d["slide"], {ee: drag}, react=press.react)]
        phases += [Phase(f"correct {k + 1}", d["correct"], {ee: drag}, react=press.react)
                   for k in range(int(s["corrections"]))]
        return phases + [Phase("raise", d["raise"], {ee: lift})]

    def grasp(self, obs: Observation) -> list[Phase]:
        g, d = self.cfg["grasp"], self.durations
        ee, hand = f"{self.grasp_side}_ee", f"{self.grasp_side}_hand"
        other = f"{self.slide_side}_ee"
        grip = PinchGrip(self.grasp_side, self.open_q, self.closed_q, target_n=self.target_n)
        self.grip = grip

        def via(o: Observation) -> np.ndarray:
            """Above the pinch point's approach line, which starts far enough in front of the
            card for the index (that goes under it) to pass its nearest corner; both fixed
            from the card's pose when the approach starts."""
            pose = o.objects[CARD]
            self._pinch = np.array([self.pinch_x, pose[1] + self.pinch_dy, pose[2]])
            nearest = float(self.card.corners_xy(pose)[:, 0].min())
            self._back = min(float(g["pre"]), nearest - self.pinch_x - float(g["index_reach"]))
            return self.pinch_ee(self._pinch + [self._back, 0.0, float(g["via_height"])])

        def fixed(back: bool, offset=(0.0, 0.0, 0.0)) -> callable:
            return lambda o: self.pinch_ee(self._pinch + [self._back if back else 0.0, 0.0, 0.0]
                                           + np.asarray(offset, float))

        def felt(o: Observation) -> bool:
            return min(grip.forces(o)) >= float(g["felt_fraction"]) * self.target_n

        park = self.home[self.slide_side].copy()
        park[:3] += np.asarray(self.cfg["slide"]["park"], float)
        return [Phase("clear", d["clear"], {other: park}),
                Phase("via", d["via"], {ee: via, hand: self.open_q}),
                Phase("pre", d["pre"], {ee: fixed(True)}),
                Phase("in", d["in"], {ee: fixed(False)}),
                Phase("close", d["close"], until=felt, timeout_s=float(g["close_timeout"]),
                      react=grip.squeeze),
                Phase("lift", d["lift"], {ee: fixed(False, g["lift"])}, react=grip.squeeze)]

    def place(self, obs: Observation) -> list[Phase]:
        p, d = self.cfg["place"], self.durations
        ee, hand = f"{self.grasp_side}_ee", f"{self.grasp_side}_hand"
        grip = self.grip
        floor = self.top + float(self.box.center[2] - self.box.half_size[2])
        rim = floor + 2 * float(self.box.half_size[2])
        centre = np.asarray(self.box.center[:2]) + [float(p["drop_dx"]), 0.0] + self.drop

        def moved(o: Observation, xy_to, z_to: float) -> np.ndarray:
            """The hand shifted by what takes the card's centre to ``xy_to`` and its lowest
            point to height ``z_to``."""
            pose, out = o.objects[CARD], o.state[EE_SLICES[self.grasp_side]].copy()
            out[:2] += np.asarray(xy_to) - pose[:2]
            out[2] += z_to - self.card.lowest_point(pose)[2]
            return out

        def over(o: Observation) -> np.ndarray:
            """The hand turned about the vertical so that the card, turning with it, lines up
            with the box (150 x 100 mm in 210 x 170 mm: it lies flat only within about 0.5 rad
            of the box's axes), as far as the arm turns (``turn``: hand yaw from the grasp's
            nominal), and placed so that its centre is over ``centre`` and its lowest point
            ``clear_height`` above the rim."""
            pose, now = o.objects[CARD], o.state[EE_SLICES[self.grasp_side]]
            rot = rotations.to_matrix(now[3:])
            card_in_hand = rot.T @ (pose[:3] - now[:3])
            low_in_hand = rot.T @ (self.card.lowest_point(pose) - now[:3])
            turned = self.hand_yaw(rot)
            delta = float(np.clip(-self.card.yaw(pose), *(self.turn_limits - turned)))
            c, s = np.cos(delta), np.sin(delta)
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ rot
            out = np.empty(3)
            out[:2] = centre - (rot @ card_in_hand)[:2]
            out[2] = rim + float(p["clear_height"]) - (rot @ low_in_hand)[2]
            return np.concatenate([out, rotations.from_matrix(rot)])

        def lower(o: Observation) -> np.ndarray:
            """Card's centre over ``centre``, the pinch point ``pinch_clearance`` above the
            rim (the fingers clear it)."""
            pose, now = o.objects[CARD], o.state[EE_SLICES[self.grasp_side]]
            pinch = now[:3] + rotations.to_matrix(now[3:]) @ self.pinch_in_hand
            out = now.copy()
            out[:2] += centre - pose[:2]
            out[2] += rim + float(p["pinch_clearance"]) - pinch[2]
            return out

        def up(o: Observation) -> np.ndarray:
            out = o.state[EE_SLICES[self.grasp_side]].copy()
            out[2] += float(p["rise"])
            return out

        def back(o: Observation) -> np.ndarray:
            out = o.state[EE_SLICES[self.grasp_side]].copy()
            out[:3] += np.asarray(p["withdraw"], float)
            return out

        return [Phase("carry", d["carry"], {ee: over}, react=grip.squeeze),
                Phase("aim", d["aim"], {ee: over}, react=grip.squeeze),   # it swung on the way
                Phase("lower", d["lower"], {ee: lower}, react=grip.squeeze),
                Phase("release", d["release"], {hand: np.asarray(p["release_hand"], float)},
                      react=grip.release),
                Phase("withdraw", d["withdraw"], {ee: back}),
                Phase("rise", d["rise"], {ee: up}),
                Phase("retreat", d["retreat"], {ee: self.home[self.grasp_side]},
                      until=self.in_box, timeout_s=float(p["settle_timeout"]))]

    # -- attempts ------------------------------------------------------------------------------
    def make(self, obs: Observation, attempt: int, start: np.ndarray) -> Script:
        """The script of one attempt from the scene as it is: slide if the card does not
        overhang, then grasp and place; nothing if it is in the box or off the table."""
        pose = obs.objects[CARD]
        if self.over_box(obs):        # placed (or falling in): wait for it to settle
            return Script(start, [Phase("wait", 0.1, until=self.in_box,
                                        timeout_s=float(self.cfg["place"]["settle_timeout"]))])
        if abs(pose[2] - (self.top + self.card.half[2])) > 0.01:   # not lying on the table
            return Script(start, [Phase("give up", 1.0, {f"{s}_ee": self.home[s] for s in self.home})])
        phases = [] if self.overhangs(obs) else self.slide(obs)
        return Script(start, phases + self.grasp(obs) + self.place(obs))


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    planner = Planner(task, first, cfg, variation, geometry)
    return Attempts(planner.make, planner.in_box, int(cfg.get("attempts", 2)))
