"""Scene predicates the task files build their subtask detectors from.

:class:`SceneQuery` reads one MuJoCo state: who touches whom (contacts grouped by object and by
hand part), object poses and velocities, and the poses each object had when the episode
started. Every predicate is ``predicate(query, **args) -> bool``; their names and arguments are
what config/tasks/*.yaml write.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable

import mujoco
import numpy as np

from star_msgs_py.contract import SIDES

HAND_PARTS = ("palm", "thumb", "index", "middle", "ring", "little")


def hand_part(body_name: str) -> tuple[str, str] | None:
    """``(side, part)`` of a hand body (part in HAND_PARTS, or "arm" for the rest of the arm)."""
    for side in SIDES:
        if body_name.startswith(f"{side}_"):
            rest = body_name[len(side) + 1:]
            if rest.startswith(("palm", "hand_base")):
                return side, "palm"
            for part in HAND_PARTS[1:]:
                if rest.startswith(part):
                    return side, part
            return side, "arm"
    return None


class SceneQuery:
    """Contacts and poses of the task objects in one simulation state."""

    def __init__(self, model: mujoco.MjModel, objects: Iterable[str], table: dict,
                 regions: dict, robot_root: int):
        self.model = model
        self.table = table
        self.regions = regions
        self.body = {name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
                     for name in objects}
        self.parts: dict[int, tuple[str, str]] = {}
        self.robot = np.zeros(model.nbody, dtype=bool)
        for b in range(model.nbody):
            root = b
            while root not in (0, robot_root):
                root = model.body_parentid[root]
            if root == robot_root:
                self.robot[b] = True
                part = hand_part(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b))
                if part is not None:
                    self.parts[b] = part
        self.corners = {name: self._body_corners(b) for name, b in self.body.items()}
        self.initial: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._touching: dict[str, set[int]] = {}
        self.data: mujoco.MjData | None = None

    def _body_corners(self, body: int) -> np.ndarray:
        """Corners of the collision geoms' boxes in the body frame, (8k, 3)."""
        corners = []
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        for g in range(self.model.ngeom):
            if self.model.geom_bodyid[g] != body or not self.model.geom_contype[g]:
                continue
            center, half = self.model.geom_aabb[g, :3], self.model.geom_aabb[g, 3:]
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, self.model.geom_quat[g])
            local = center + signs * half
            corners.append(self.model.geom_pos[g] + local @ rot.reshape(3, 3).T)
        return np.concatenate(corners)

    # -- state ---------------------------------------------------------------------------------
    def update(self, data: mujoco.MjData) -> None:
        """Read contacts of the current state (call after a physics step)."""
        self.data = data
        ncon = data.ncon
        geoms = data.contact.geom[:ncon]
        bodies = self.model.geom_bodyid[geoms] if ncon else np.zeros((0, 2), dtype=int)
        self._touching = {}
        for name, b in self.body.items():
            rows = np.nonzero((bodies == b).any(axis=1))[0]
            others = bodies[rows].ravel()
            self._touching[name] = set(others[others != b].tolist())

    def start_episode(self, data: mujoco.MjData) -> None:
        """Remember every object's pose as the episode's starting pose."""
        self.update(data)
        self.initial = {name: self.pose(name) for name in self.body}

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation matrix (3, 3)) of an object's body frame."""
        b = self.body[name]
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def speed(self, name: str) -> float:
        velocity = np.empty(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY,
                                 self.body[name], velocity, 0)
        return float(np.linalg.norm(velocity[3:]))

    def touching(self, name: str) -> set[int]:
        return self._touching[name]

    def hand_parts_touching(self, name: str) -> dict[str, set[str]]:
        """Side -> hand parts (not "arm") in contact with the object."""
        parts: dict[str, set[str]] = {side: set() for side in SIDES}
        for b in self._touching[name]:
            side_part = self.parts.get(b)
            if side_part is not None and side_part[1] != "arm":
                parts[side_part[0]].add(side_part[1])
        return parts

    def touches_static(self, name: str) -> bool:
        """In contact with the world body: table, fixtures or floor."""
        return 0 in self._touching[name]

    def touches_robot(self, name: str) -> bool:
        return any(self.robot[b] for b in self._touching[name])

    def in_region(self, name: str, region: str) -> bool:
        spec = self.regions[region]
        center = np.array(spec.center) + [0.0, 0.0, float(self.table["height"])]
        return bool(np.all(np.abs(self.pose(name)[0] - center) <= np.array(spec.half_size)))


# -- predicates --------------------------------------------------------------------------------
def held(q: SceneQuery, object: str, hand: str = "any", parts: int = 2, thumb: bool = False) -> bool:
    """Touched by at least ``parts`` distinct parts of one hand (palm, thumb, fingers)."""
    for side, touching in q.hand_parts_touching(object).items():
        if hand not in ("any", side):
            continue
        if len(touching) >= parts and (not thumb or "thumb" in touching):
            return True
    return False


def lifted(q: SceneQuery, object: str, clearance: float = 0.0) -> bool:
    """Off the table and fixtures, and at least ``clearance`` above its starting height."""
    height = q.pose(object)[0][2] - q.initial[object][0][2]
    return not q.touches_static(object) and height >= clearance


def resting(q: SceneQuery, object: str, max_speed: float = 0.05) -> bool:
    """On the table or a fixture, untouched by the robot, and (nearly) still."""
    return (q.touches_static(object) and not q.touches_robot(object)
            and q.speed(object) <= max_speed)


def released(q: SceneQuery, object: str) -> bool:
    """Untouched by the robot."""
    return not q.touches_robot(object)


def _axis_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def rotated(q: SceneQuery, object: str, min_deg: float, axis=(0.0, 0.0, 1.0)) -> bool:
    """The object's body ``axis`` turned by at least ``min_deg`` since the episode started."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return _axis_angle_deg(q.pose(object)[1] @ axis, q.initial[object][1] @ axis) >= min_deg


def tilted(q: SceneQuery, object: str, min_deg: float) -> bool:
    """The object's z axis tipped by at least ``min_deg`` from where it started."""
    return rotated(q, object, min_deg)


def upright(q: SceneQuery, objects: list[str], max_deg: float) -> bool:
    """Every listed object's z axis within ``max_deg`` of where it started (nothing toppled)."""
    return not any(rotated(q, name, max_deg) for name in objects)


def displaced(q: SceneQuery, object: str, min_m: float) -> bool:
    """Moved at least ``min_m`` from its starting position."""
    return float(np.linalg.norm(q.pose(object)[0] - q.initial[object][0])) >= min_m


def overhang(q: SceneQuery, object: str, min_m: float) -> bool:
    """Some part of the object reaches at least ``min_m`` beyond the table top's outline."""
    position, rotation = q.pose(object)
    corners = position + q.corners[object] @ rotation.T
    center = np.asarray(q.table["center"], dtype=float)
    half = np.asarray(q.table["half_size"], dtype=float)
    beyond = np.maximum(np.abs(corners[:, :2] - center) - half, 0.0).max(axis=1)
    return float(beyond.max()) >= min_m


def inside(q: SceneQuery, object: str, region: str) -> bool:
    """The object's origin lies inside the region (or container)."""
    return q.in_region(object, region)


def outside(q: SceneQuery, object: str, region: str) -> bool:
    return not q.in_region(object, region)


PREDICATES: dict[str, Callable[..., bool]] = {
    fn.__name__: fn for fn in (held, lifted, resting, released, rotated, tilted, upright,
                               displaced, overhang, inside, outside)}


def evaluate(q: SceneQuery, condition: dict) -> bool:
    """Evaluate one task-file condition: ``{predicate: args}``, ``{all: [...]}`` or ``{any: [...]}``."""
    (key, value), = condition.items()
    if key == "all":
        return all(evaluate(q, c) for c in value)
    if key == "any":
        return any(evaluate(q, c) for c in value)
    return PREDICATES[key](q, **value)
