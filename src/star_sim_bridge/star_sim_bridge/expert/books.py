"""Stacked-book retrieval: hook the target book's top with the index finger and tip it out of
the row, grasp its exposed top with thumb and middle finger, draw it out, stand it on the table.

The books stand 1 mm apart, so nothing can reach their sides until the target is tipped: the
index fingertip presses on the book's top face (friction, ``press`` into it) and the hand follows
the arc of a book tipping forward about its front-bottom edge, while the hand turns about the
pinch axis so that thumb and middle, held open across the book, come down beside its top as it
leaves the row (they start above the neighbours' tops). At ``tilt_deg`` the exposed top is in
front of the neighbours: the thumb-middle pinch closes by touch (:class:`~.grip.PinchGrip`),
the index curls off, and the hand draws the book out along its own long axis (its bottom slides
off the table and it swings to hang below the pinch). The hand then stands it on the table
beside the row, using where the book really sits in the hand (ground truth), and lets go.

The hand poses are planned in the book's frame from the hand's kinematics
(:class:`~.hand_geometry.HandGeometry`): the left hand's grasp puts its thumb on the book's +y
side with the wrist above (the right hand mirrors it), the index flexion that brings its tip
over the pinch's centre plane and the hand turn that puts the pinch ``grasp_point`` below the
index contact are searched at plan time. Configured in config/experts/stacked_book_retrieval.yaml.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES

from ..tasks.spec import TaskSpec
from .base import Expert, NoExpertError
from .grip import PinchGrip
from .hand_geometry import HandGeometry, frame_from_axes
from .script import Observation, Phase, Script, minimum_jerk
from .variation import Variation

TARGET = "target_book"
INDEX_MCP = 6                           # index of index_mcp in a hand's 10 joints
_MIRROR = np.diag([1.0, -1.0, 1.0])     # left <-> right through the book's x-z plane


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tilt_of(pose: np.ndarray) -> float:
    """How far (rad) a book's long axis leans toward the robot (-x) from upright."""
    z = rotations.to_matrix(np.asarray(pose[3:], float))[:, 2]
    return float(np.arctan2(-z[0], z[2]))


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return np.concatenate([position, rotations.from_matrix(rotation)])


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
    """Poses of one hand relative to the book (book frame: x back, y left, z up), for the
    thumb-middle pinch across the book's thickness (computed for the left hand, mirrored)."""

    def __init__(self, geometry: HandGeometry, side: str, pinch_q: np.ndarray):
        self.geometry, self.side = geometry, side
        self.mirror = _MIRROR if side == "right" else np.eye(3)
        self.pinch, axis = geometry.pinch("left", pinch_q, "middle")
        self.pinch = self.mirror @ self.pinch
        self.frame = frame_from_axes(axis, np.array([0.0, 1.0, 0.0]))   # left hand frame

    def rotation(self, turn: float) -> np.ndarray:
        """Hand rotation in the book frame: thumb -> middle along -y (left hand), the hand
        turned by ``turn`` rad about that axis."""
        across = np.array([np.cos(turn), 0.0, -np.sin(turn)])
        rot = frame_from_axes(np.array([0.0, -1.0, 0.0]), across) @ self.frame.T
        return self.mirror @ rot @ self.mirror

    def lowest_index_point(self, q: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The index distal phalanx's lowest point in the book frame's z (hand frame), at the
        finger's mid-width."""
        points = self.geometry.distal_points(self.side, q, ("index",))
        low = points[np.argmin((points @ rot.T)[:, 2])]
        return np.array([low[0], points[:, 1].mean(), low[2]])

    def index_from_pinch(self, q: np.ndarray, turn: float) -> np.ndarray:
        """Book-frame offset from the pinch point to the index's lowest point."""
        rot = self.rotation(turn)
        return rot @ (self.lowest_index_point(q, rot) - self.pinch)

    def hook(self, q: np.ndarray, turn: float, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the hand base in the book frame that puts the index's
        lowest point at ``contact`` and the pinch centred on the book's mid-plane (y = 0)."""
        rot = self.rotation(turn)
        position = contact - rot @ self.lowest_index_point(q, rot)
        position[1] -= (position + rot @ self.pinch)[1]
        return position, rot


def _gap(geometry: HandGeometry, side: str, q: np.ndarray) -> float:
    tips = geometry.tips(side, q)
    return float(np.linalg.norm(tips["thumb"][0] - tips["middle"][0]))


def _follow(side: str, path, duration: float, then=None):
    """A phase ``react`` moving the side's EE along ``path(obs, s)``, s 0 -> 1 on a
    minimum-jerk profile over ``duration``; ``then(obs, command)`` (e.g. a grip) after."""
    clock = {}

    def react(obs: Observation, command: np.ndarray) -> np.ndarray:
        start = clock.setdefault("t0", obs.time_s)
        out = np.array(command, dtype=float)
        out[EE_SLICES[side]] = path(obs, minimum_jerk((obs.time_s - start) / duration))
        return then(obs, out) if then else out
    return react


def plan(task: TaskSpec, first: Observation, cfg: dict, variation: Variation,
         geometry: HandGeometry) -> Expert:
    spec = next((o for o in task.objects if o["name"] == TARGET), None)
    if spec is None or TARGET not in first.objects:
        raise NoExpertError(f"task {task.name!r} has no {TARGET!r}")
    half = np.asarray(spec["geoms"][0]["size"], float)
    pose = first.objects[TARGET]
    side = cfg.get("side", "auto")
    if side == "auto":
        side = "left" if pose[1] >= 0.0 else "right"
    mirror = _MIRROR if side == "right" else np.eye(3)
    ee, hand = f"{side}_ee", f"{side}_hand"
    book = TippingBook(pose, half)
    T = {k: variation.duration(v) for k, v in cfg["phases"].items()}
    open_q, closed_q = (np.asarray(cfg["hands"][k], float) for k in ("open", "closed"))

    # The pinch geometry where thumb and middle meet the book's faces.
    closure = np.linspace(0.0, 1.0, 41)
    gaps = [_gap(geometry, side, open_q + s * (closed_q - open_q)) for s in closure]
    at_book = float(np.interp(-2 * half[1], -np.array(gaps), closure))
    on_book = HandOnBook(geometry, side, open_q + at_book * (closed_q - open_q))
    # Index flexion that puts its tip over the pinch's centre plane (mid-thickness).
    flexions = np.linspace(0.3, 1.3, 51)
    off_plane = [abs(on_book.index_from_pinch(np.r_[open_q[:6], f, open_q[7:]], 0.0)[1])
                 for f in flexions]
    open_q[INDEX_MCP] = closed_q[INDEX_MCP] = float(flexions[int(np.argmin(off_plane))])
    # Hand turn that puts the pinch grasp depth below the index contact.
    press = variation.value(cfg["press"], cfg["press_spread"])
    grasp_x, depth = np.asarray(cfg["grasp_point"], float) + variation.offset(cfg["grasp_spread"], 2)
    turns = np.radians(np.arange(-60.0, 60.01, 0.5))
    rise = [on_book.index_from_pinch(open_q, t)[2] for t in turns]
    grasp_turn = float(turns[int(np.argmin(np.abs(np.array(rise) - (depth - press))))])
    reach = on_book.index_from_pinch(open_q, grasp_turn)[0]
    contact = mirror @ np.array([grasp_x + reach, 0.0, half[2] - press])
    hook_turn = grasp_turn + np.radians(variation.value(cfg["hook_turn_deg"], cfg["hook_turn_spread_deg"]))
    tilt = np.radians(variation.value(cfg["tilt_deg"], cfg["tilt_spread_deg"]))

    def on_tipped(angle: float, turn: float, lift: float = 0.0) -> np.ndarray:
        """EE pose with the index on the book tipped by ``angle``, the hand turned by ``turn``."""
        centre, rot = book.at(angle)
        position, rot_hand = on_book.hook(open_q, turn, contact + [0.0, 0.0, lift])
        return _pose(centre + rot @ position, rot @ rot_hand)

    grasp_ee = on_tipped(tilt, grasp_turn)
    out = book.at(tilt)[1][:, 2] * cfg["extract"] + [0.0, 0.0, cfg["extract_up"]]
    grip = PinchGrip(side, open_q, closed_q, fingers=("thumb", "middle"),
                     target_n=variation.value(cfg["grip_n"], cfg["grip_spread_n"]))
    index = HAND_SLICES[side].start + INDEX_MCP
    held: dict = {}          # filled while playing: curl start, the book as it sits in the hand
    curled = float(cfg["index_off_mcp"])

    def squeeze(obs: Observation, command: np.ndarray) -> np.ndarray:
        """Grip by touch with the index curled off the book."""
        command = grip.squeeze(obs, command)
        command[index] = curled
        return command

    def curl_off(obs: Observation, command: np.ndarray) -> np.ndarray:
        command = grip.squeeze(obs, command)
        start = held.setdefault("curl_t0", obs.time_s)
        s = minimum_jerk((obs.time_s - start) / T["curl"])
        command[index] = open_q[INDEX_MCP] + s * (curled - open_q[INDEX_MCP])
        return command

    # Where the book goes: beside the row on the hand's side, standing.
    place = np.array(cfg["place"], float) + variation.offset(cfg["place_spread"], 2)
    place = np.array([place[0], pose[1] + mirror[1, 1] * place[1]])
    top = float(task.table["height"])

    def standing(obs: Observation, angle: float | None, lift: float) -> np.ndarray:
        """EE pose that puts the book, as it sits in the hand now, leaning by ``angle`` (None:
        as it hangs now) with its front-bottom edge ``lift`` above the place point."""
        if "in_hand" not in held:
            h, b = obs.state[EE_SLICES[side]], obs.objects[TARGET]
            rot_h = rotations.to_matrix(h[3:])
            held["in_hand"] = (rot_h.T @ (b[:3] - h[:3]), rot_h.T @ rotations.to_matrix(b[3:]))
            held["tilt"] = tilt_of(b)
        offset, rot_in_hand = held["in_hand"]
        rot_book = _rot_y(-(held["tilt"] if angle is None else angle)) @ book.rot0
        centre = np.array([place[0] - half[0], place[1], top + lift]) + rot_book @ [half[0], 0.0, half[2]]
        rot_hand = rot_book @ rot_in_hand.T
        return _pose(centre - rot_hand @ offset, rot_hand)

    def setting(obs: Observation, s: float) -> np.ndarray:
        return standing(obs, (1.0 - s) * held["tilt"] + s * np.radians(cfg["set_deg"]), 0.0)

    home = first.state[EE_SLICES[side]].copy()
    high = np.r_[home[:3] + [0.0, 0.0, cfg["clearance"]], home[3:]]
    above = variation.value(cfg["above"], cfg["above_spread"])
    phases = [
        Phase("raise", T["raise"], {ee: high, hand: open_q}),
        Phase("reach", T["reach"], {ee: on_tipped(0.0, hook_turn, above)}),
        Phase("hook", T["hook"], {ee: on_tipped(0.0, hook_turn)}),
        Phase("pull", T["pull"], react=_follow(side, lambda obs, s: on_tipped(
            s * tilt, hook_turn + s * (grasp_turn - hook_turn)), T["pull"])),
        Phase("grasp", T["grasp"], {ee: grasp_ee}, react=grip.squeeze),
        Phase("curl", T["curl"], react=curl_off),
        Phase("extract", T["extract"], react=_follow(
            side, lambda obs, s: np.r_[grasp_ee[:3] + s * out, grasp_ee[3:]], T["extract"], squeeze)),
        Phase("carry", T["carry"], {ee: lambda obs: standing(obs, None, cfg["place_above"])},
              react=squeeze),
        Phase("lower", T["lower"], {ee: lambda obs: standing(obs, None, 0.0)}, react=squeeze),
        Phase("set", T["set"], react=_follow(side, setting, T["set"], squeeze)),
        Phase("release", T["release"], {hand: open_q}, react=grip.release),
        Phase("retreat", T["retreat"], {ee: lambda obs: np.r_[
            obs.state[EE_SLICES[side]][:3] + [0.0, 0.0, cfg["retreat_up"]],
            obs.state[EE_SLICES[side]][3:]]}),
        Phase("return", T["return"], {ee: high}),
        Phase("home", T["home"], {ee: home}),
    ]
    return Script(first.state.copy(), phases)
