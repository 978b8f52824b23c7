"""Stacked-book retrieval: hook the target book's top with the index finger and tip it out of
the row, grasp its exposed top with thumb and middle finger, draw it out, stand it on the table.

The books stand 1 mm apart, so nothing reaches their sides until the target is tipped. The
index fingertip presses on the book's top face (friction; ``press`` into it) and the hand
follows the arc of the book tipping forward about its front-bottom edge, thumb and middle held
up out of the neighbours' way (``hands.pull``). At ``tilt_deg`` the book's top stands in front
of the neighbours: the hand moves onto the grasp pose computed from where the book really is
(ground truth), a little to the thumb's side so the thumb can swing down beside the book
(``aside``), the thumb and middle open across the book (``hands.open``), the hand centres, and
the thumb-middle pinch closes by touch (:class:`~.grip.PinchGrip`, ``grip_n``). The index
curls off, the hand draws the book out along its own long axis (its bottom slides off the table
and it swings to hang below the pinch), carries it beside the row, sets it upright on the table
from where it really sits in the hand, opens and returns.

The hand poses are planned in the book's frame from the hand's kinematics
(:class:`~.hand_geometry.HandGeometry`): the left hand's thumb on the book's +y side with the
wrist above (the right hand mirrors it: each takes the books on its side of the row). At plan
time: the closure at which thumb and middle are the book's thickness apart, the index flexion
that brings its tip over the pinch's centre plane, and the hand turn about the pinch axis that
puts the pinch ``grasp_point`` below the index contact. If an attempt ends with the book
standing in the row again (it slipped off the finger), the next starts from there
(:class:`~.base.Attempts`). Configured in config/experts/stacked_book_retrieval.yaml.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError
from .grip import PinchGrip
from .hand_geometry import HandGeometry, frame_from_axes
from .script import Observation, Phase, Script, minimum_jerk
from .variation import Variation

TARGET = "target_book"
INDEX_MCP = 6                           # index_mcp among a hand's 10 joints
_MIRROR = np.diag([1.0, -1.0, 1.0])     # left <-> right through the book's x-z plane


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return np.concatenate([position, rotations.from_matrix(rotation)])


def tilt_of(pose: np.ndarray) -> float:
    """How far (rad) a book's long axis leans toward the robot (-x) from upright."""
    z = rotations.to_matrix(np.asarray(pose[3:], float))[:, 2]
    return float(np.arctan2(-z[0], z[2]))


class TippingBook:
    """A book (box of half extents ``half``) tipping toward the robot about its front-bottom
    edge, from its pose at rest."""

    def __init__(self, pose: np.ndarray, half: np.ndarray):
        self.rot0 = rotations.to_matrix(np.asarray(pose[3:], float))
        self.half = np.asarray(half, float)
        self.pivot = np.asarray(pose[:3], float) + self.rot0 @ [-self.half[0], 0.0, -self.half[2]]

    def at(self, tilt: float) -> tuple[np.ndarray, np.ndarray]:
        """(centre, rotation) of the book tipped by ``tilt`` rad."""
        rot = _rot_y(-tilt) @ self.rot0
        return self.pivot + rot @ [self.half[0], 0.0, self.half[2]], rot


class HandOnBook:
    """Poses of one hand relative to the book (book frame: x back, y left, z up) for the
    thumb-middle pinch across the book's thickness, computed for the left hand and mirrored."""

    def __init__(self, geometry: HandGeometry, side: str, pinch_q: np.ndarray):
        self.geometry, self.side = geometry, side
        self.mirror = _MIRROR if side == "right" else np.eye(3)
        pinch, axis = geometry.pinch("left", pinch_q, "middle")
        self.pinch = self.mirror @ pinch
        self.frame = frame_from_axes(axis, np.array([0.0, 1.0, 0.0]))   # the left hand's

    def rotation(self, turn: float) -> np.ndarray:
        """Hand rotation in the book frame: thumb -> middle along -y (left hand), the hand
        turned by ``turn`` rad about that axis."""
        across = np.array([np.cos(turn), 0.0, -np.sin(turn)])
        rot = frame_from_axes(np.array([0.0, -1.0, 0.0]), across) @ self.frame.T
        return self.mirror @ rot @ self.mirror

    def lowest_index_point(self, q: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The index distal phalanx's lowest point along the book's z (hand frame), taken at
        the finger's mid-width."""
        points = self.geometry.distal_points(self.side, q, ("index",))
        low = points[np.argmin((points @ rot.T)[:, 2])]
        return np.array([low[0], points[:, 1].mean(), low[2]])

    def index_from_pinch(self, q: np.ndarray, turn: float) -> np.ndarray:
        """Book-frame offset from the pinch point to the index's lowest point."""
        rot = self.rotation(turn)
        return rot @ (self.lowest_index_point(q, rot) - self.pinch)

    def hook(self, q: np.ndarray, turn: float,
             contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the hand base in the book frame that puts the index's
        lowest point at ``contact`` and the pinch on the book's mid-plane (y = 0)."""
        rot = self.rotation(turn)
        position = contact - rot @ self.lowest_index_point(q, rot)
        position[1] -= (position + rot @ self.pinch)[1]
        return position, rot


@dataclass(frozen=True)
class Grasp:
    """One episode's hand configurations and hook/grasp geometry (book frame)."""

    side: str
    on_book: HandOnBook
    pull_q: np.ndarray          # hand while hooking and pulling: thumb and middle held up
    open_q: np.ndarray          # thumb and middle open across the book
    closed_q: np.ndarray        # the pinch's closed end (PinchGrip closes toward it)
    contact: np.ndarray         # index contact on the book's top (book frame)
    hook_turn: float            # hand turn about the pinch axis while hooking (rad)
    grasp_turn: float           # ... at the grasp
    tilt: float                 # how far the book is tipped before the grasp (rad)

    @property
    def mirror(self) -> np.ndarray:
        return self.on_book.mirror


def _grasp(geometry: HandGeometry, side: str, half: np.ndarray, cfg: dict,
           variation: Variation) -> Grasp:
    """Search the hand's kinematics for the pinch across the book, the index over its centre
    plane and the turn that puts the grasp point below the index contact."""
    hands = {k: np.asarray(cfg["hands"][k], float) for k in ("pull", "open", "closed")}
    opened, closed = hands["open"], hands["closed"]
    closure = np.linspace(0.0, 1.0, 41)
    gaps = []
    for s in closure:
        tips = geometry.tips(side, opened + s * (closed - opened))
        gaps.append(np.linalg.norm(tips["thumb"][0] - tips["middle"][0]))
    at_book = float(np.interp(-2 * half[1], -np.array(gaps), closure))
    on_book = HandOnBook(geometry, side, opened + at_book * (closed - opened))
    flexions = np.linspace(0.3, 1.3, 51)
    off_plane = [abs(on_book.index_from_pinch(
        np.r_[opened[:INDEX_MCP], f, opened[INDEX_MCP + 1:]], 0.0)[1]) for f in flexions]
    for q in hands.values():
        q[INDEX_MCP] = float(flexions[int(np.argmin(off_plane))])
    press = variation.value(cfg["press"], cfg["press_spread"])
    grasp_x, depth = (np.asarray(cfg["grasp_point"], float)
                      + variation.offset(cfg["grasp_spread"], 2))
    turns = np.radians(np.arange(-60.0, 60.01, 0.5))
    rise = np.array([on_book.index_from_pinch(opened, t)[2] for t in turns])
    grasp_turn = float(turns[int(np.argmin(np.abs(rise - (depth - press))))])
    reach = on_book.index_from_pinch(opened, grasp_turn)[0]
    hook_turn = grasp_turn + np.radians(variation.value(cfg["hook_turn_deg"],
                                                        cfg["hook_turn_spread_deg"]))
    return Grasp(side, on_book, hands["pull"], opened, closed,
                 on_book.mirror @ np.array([grasp_x + reach, 0.0, half[2] - press]),
                 hook_turn, grasp_turn,
                 np.radians(variation.value(cfg["tilt_deg"], cfg["tilt_spread_deg"])))


def _follow(side: str, path, duration: float, then=None):
    """A phase ``react`` moving the side's EE along ``path(obs, s)``, s 0 -> 1 on a
    minimum-jerk profile over ``duration``; ``then(obs, command)`` (a grip) after it."""
    clock = {}

    def react(obs: Observation, command: np.ndarray) -> np.ndarray:
        start = clock.setdefault("t0", obs.time_s)
        out = np.array(command, dtype=float)
        out[EE_SLICES[side]] = path(obs, minimum_jerk((obs.time_s - start) / duration))
        return then(obs, out) if then else out
    return react


class _Attempt:
    """The phases of one retrieval, planned from the book's pose when the reach starts."""

    def __init__(self, grasp: Grasp, half: np.ndarray, cfg: dict, times: dict, grip_n: float,
                 place: np.ndarray, table_top: float):
        self.g, self.half, self.cfg, self.T = grasp, half, cfg, times
        self.place, self.top = place, table_top
        self.book: TippingBook | None = None
        self.grip = PinchGrip(grasp.side, grasp.open_q, grasp.closed_q,
                              fingers=("thumb", "middle"), target_n=grip_n)
        self.index = HAND_SLICES[grasp.side].start + INDEX_MCP
        self.ee = EE_SLICES[grasp.side]
        self.held: dict = {}    # filled while playing: the book as it sits in the hand, ...

    # -- poses ---------------------------------------------------------------------------------
    def reaching(self, above: np.ndarray):
        """Target: above the hook, for the book where it stands now."""
        def target(obs: Observation) -> np.ndarray:
            self.book = TippingBook(obs.objects[TARGET], self.half)
            return self.on_tipped(0.0, self.g.hook_turn, above)
        return target

    def on_tipped(self, angle: float, turn: float, lift=(0.0, 0.0, 0.0)) -> np.ndarray:
        """EE pose with the index on the book tipped by ``angle``, the hand turned by ``turn``."""
        centre, rot = self.book.at(angle)
        position, rot_hand = self.g.on_book.hook(self.g.open_q, turn, self.g.contact + lift)
        return _pose(centre + rot @ position, rot @ rot_hand)

    def pulling(self, obs: Observation, s: float) -> np.ndarray:
        g = self.g
        return self.on_tipped(s * g.tilt, g.hook_turn + s * (g.grasp_turn - g.hook_turn))

    def on_book_now(self, aside: float):
        """Target: the grasp pose on the book where it really is now (it may lag the plan),
        the hand ``aside`` toward the thumb's side."""
        def target(obs: Observation) -> np.ndarray:
            book = obs.objects[TARGET]
            rot = rotations.to_matrix(book[3:])
            g = self.g
            position, rot_hand = g.on_book.hook(g.open_q, g.grasp_turn, g.contact)
            position = position + g.mirror @ [0.0, aside, 0.0]
            return _pose(book[:3] + rot @ position, rot @ rot_hand)
        return target

    def drawing_out(self, obs: Observation, s: float) -> np.ndarray:
        """Along the book's long axis (as it is when the draw starts), and up."""
        if "draw" not in self.held:
            axis = rotations.to_matrix(obs.objects[TARGET][3:])[:, 2]
            self.held["draw"] = (obs.state[self.ee].copy(),
                                 axis * self.cfg["extract"] + [0.0, 0.0, self.cfg["extract_up"]])
        start, out = self.held["draw"]
        return np.r_[start[:3] + s * out, start[3:]]

    def standing(self, obs: Observation, angle: float | None, lift: float) -> np.ndarray:
        """EE pose that puts the book, as it sits in the hand now, leaning by ``angle`` (None:
        as it hangs now) on its lower bottom edge ``lift`` above the place point."""
        if "in_hand" not in self.held:
            hand, book = obs.state[self.ee], obs.objects[TARGET]
            rot_hand = rotations.to_matrix(hand[3:])
            self.held["in_hand"] = (rot_hand.T @ (book[:3] - hand[:3]),
                                    rot_hand.T @ rotations.to_matrix(book[3:]))
            self.held["tilt"] = tilt_of(book)
        offset, rot_in_hand = self.held["in_hand"]
        angle = self.held["tilt"] if angle is None else angle
        rot_book = _rot_y(-angle) @ self.book.rot0
        half = self.half
        edge = half[0] if angle >= 0.0 else -half[0]
        centre = np.array([self.place[0] - edge, self.place[1], self.top + lift]) + \
            rot_book @ [edge, 0.0, half[2]]
        rot_hand = rot_book @ rot_in_hand.T
        return _pose(centre - rot_hand @ offset, rot_hand)

    def setting(self, obs: Observation, s: float) -> np.ndarray:
        upright = np.radians(self.cfg["set_deg"])
        return self.standing(obs, (1.0 - s) * self.held["tilt"] + s * upright, 0.0)

    def backed_off(self, obs: Observation) -> np.ndarray:
        now = obs.state[self.ee]
        return np.r_[now[:3] + [0.0, 0.0, self.cfg["retreat_up"]], now[3:]]

    # -- hand ----------------------------------------------------------------------------------
    def squeeze(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        """Grip by touch, the index curled off the book."""
        command = self.grip.squeeze(obs, command)
        command[self.index] = self.cfg["index_off_mcp"]
        return command

    def curl_off(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        command = self.grip.squeeze(obs, command)
        s = minimum_jerk((obs.time_s - self.held.setdefault("curl", obs.time_s)) / self.T["curl"])
        start = self.g.open_q[INDEX_MCP]
        command[self.index] = start + s * (self.cfg["index_off_mcp"] - start)
        return command

    # -- conditions ------------------------------------------------------------------------------
    def tipped(self, obs: Observation) -> bool:
        return tilt_of(obs.objects[TARGET]) > self.g.tilt - np.radians(self.cfg["tilt_slack_deg"])

    def gripped(self, obs: Observation) -> bool:
        return min(self.grip.forces(obs)) > 0.5 * self.grip.target_n

    def drawn(self, obs: Observation) -> bool:
        """Risen ``lifted`` above where it stood (out of the row, in the hand)."""
        return obs.objects[TARGET][2] > self.book.pivot[2] + self.half[2] + self.cfg["lifted"]

    def phases(self, first: list[Phase], above: np.ndarray, home: np.ndarray,
               high: np.ndarray) -> list[Phase]:
        """``first`` (from the start pose to the hook's height), then the retrieval; ``above``:
        the reach's end relative to the hook, ``high`` and ``home``: the way back."""
        g, T, cfg, side = self.g, self.T, self.cfg, self.g.side
        ee, hand = f"{side}_ee", f"{side}_hand"
        wait = cfg["timeout"]
        return first + [
            Phase("reach", T["reach"], {ee: self.reaching(above)}),
            Phase("hook", T["hook"], {ee: lambda obs: self.on_tipped(0.0, g.hook_turn)}),
            Phase("pull", T["pull"], react=_follow(side, self.pulling, T["pull"]),
                  until=self.tipped, timeout_s=wait),
            Phase("aside", T["preshape"], {ee: self.on_book_now(cfg["aside"])}),
            Phase("preshape", T["preshape"], {hand: g.open_q}),
            Phase("centre", T["preshape"], {ee: self.on_book_now(0.0)}),
            Phase("grasp", T["grasp"], react=self.grip.squeeze, until=self.gripped, timeout_s=wait),
            Phase("curl", T["curl"], react=self.curl_off),
            Phase("extract", T["extract"], react=_follow(side, self.drawing_out, T["extract"],
                                                         self.squeeze),
                  until=self.drawn, timeout_s=wait),
            Phase("carry", T["carry"], {ee: lambda obs: self.standing(
                obs, None, cfg["place_above"])}, react=self.squeeze),
            Phase("lower", T["lower"], {ee: lambda obs: self.standing(obs, None, 0.0)},
                  react=self.squeeze),
            Phase("set", T["set"], react=_follow(side, self.setting, T["set"], self.squeeze)),
            Phase("release", T["release"], {hand: g.open_q}, react=self.grip.release),
            Phase("retreat", T["retreat"], {ee: self.backed_off}),
            Phase("return", T["return"], {ee: high}),
            Phase("home", T["home"], {ee: home}),
        ]


class _Row:
    """Whether the target is still in the row (then another attempt can take it) and stands
    upright there (then it can be tipped)."""

    def __init__(self, task: TaskSpec, max_tilt_deg: float = 5.0):
        shelf = task.regions["shelf"]
        self.center = np.asarray(shelf.center) + [0.0, 0.0, float(task.table["height"])]
        self.half = np.asarray(shelf.half_size)
        self.max_tilt = np.radians(max_tilt_deg)

    def inside(self, obs: Observation) -> bool:
        return bool(np.all(np.abs(obs.objects[TARGET][:3] - self.center) <= self.half))

    def standing_in(self, obs: Observation) -> bool:
        z = rotations.to_matrix(obs.objects[TARGET][3:])[:, 2]
        return self.inside(obs) and float(np.arccos(np.clip(z[2], -1.0, 1.0))) < self.max_tilt


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    spec = next((o for o in task.objects if o["name"] == TARGET), None)
    if spec is None or TARGET not in first.objects or "shelf" not in task.regions:
        raise NoExpertError(f"task {task.name!r} has no {TARGET!r} in a 'shelf' region")
    half = np.asarray(spec["geoms"][0]["size"], float)
    side = cfg.get("side", "auto")
    if side == "auto":
        side = "left" if first.objects[TARGET][1] >= 0.0 else "right"
    grasp = _grasp(geometry, side, half, cfg, variation)
    times = {k: variation.duration(v, cfg["duration_spread"]) for k, v in cfg["phases"].items()}
    grip_n = variation.value(cfg["grip_n"], cfg["grip_spread_n"])
    above = grasp.mirror @ variation.offset(cfg["approach_spread"]) + \
        [0.0, 0.0, variation.value(cfg["above"], cfg["above_spread"])]
    place = np.asarray(cfg["place"], float) + variation.offset(cfg["place_spread"], 2)
    place = np.array([place[0], first.objects[TARGET][1] + grasp.mirror[1, 1] * place[1]])
    ee, hand = f"{side}_ee", f"{side}_hand"
    home = first.state[EE_SLICES[side]].copy()
    high = np.r_[home[:3] + [0.0, 0.0, cfg["clearance"]], home[3:]]
    row = _Row(task)

    def attempt(obs: Observation, k: int, start: np.ndarray) -> Script:
        steps = _Attempt(grasp, half, cfg, times, grip_n, place, float(task.table["height"]))
        if k == 0:
            first_moves = [Phase("raise", times["raise"], {ee: high, hand: grasp.pull_q})]
        else:   # off the book (it falls back into its slot), wait until it stands again
            first_moves = [Phase("back off", times["retreat"],
                                 {ee: steps.backed_off, hand: grasp.pull_q}),
                           Phase("settle", 0.3, until=row.standing_in, timeout_s=cfg["timeout"])]
        return Script(start, steps.phases(first_moves, above, home, high))

    return Attempts(attempt, lambda obs: not row.inside(obs), int(cfg["attempts"]))
