"""Scripted expert demonstrations for the simulated tasks (no ROS): a timed plan of
end-effector and hand targets, sampled into 64-dim absolute actions.

Privileged: the plan reads the seeded object poses from the task file (``object_poses``, the
function the sim resets with), not from the cameras, and starts from the robot's measured state.
Waypoints are joined by minimum-jerk profiles (positions and hand joints) and slerp
(orientations). Configured in config/expert.yaml; a task without an entry there raises
:class:`NoExpertError`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from star_msgs_py import rotations
from star_msgs_py.contract import SIDES
from star_msgs_py.paths import config_path
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, check_vector, pack

from ..tasks.initial_state import object_poses
from ..tasks.spec import TaskSpec

_MIRROR = np.diag([1.0, -1.0, 1.0])   # left <-> right through the x-z plane of base_link


class NoExpertError(ValueError):
    """The expert has no plan for this task (or the plan's configuration is incomplete)."""


@dataclass(frozen=True)
class Waypoint:
    """Targets reached at ``time_s`` after the plan starts."""

    time_s: float
    vector: np.ndarray           # (64,) absolute action: both EE poses and both hands


class ScriptedPlan:
    """Waypoints -> the action at any time (held after the last waypoint)."""

    def __init__(self, waypoints: list[Waypoint]):
        if not waypoints or waypoints[0].time_s != 0.0:
            raise ValueError("a plan starts with a waypoint at time 0")
        if any(b.time_s <= a.time_s for a, b in zip(waypoints, waypoints[1:])):
            raise ValueError("waypoint times must increase")
        self.waypoints = waypoints

    @property
    def duration_s(self) -> float:
        return self.waypoints[-1].time_s

    def action(self, t_s: float) -> np.ndarray:
        """(64,) float32 absolute action at ``t_s`` seconds after the start."""
        w = self.waypoints
        if t_s <= 0.0:
            return w[0].vector.copy()
        if t_s >= self.duration_s:
            return w[-1].vector.copy()
        k = int(np.searchsorted([p.time_s for p in w], t_s, side="right")) - 1
        a, b = w[k], w[k + 1]
        s = (t_s - a.time_s) / (b.time_s - a.time_s)
        s = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)          # minimum jerk, 0 -> 1
        out = a.vector + s * (b.vector - a.vector)
        for side in SIDES:
            quat = EE_SLICES[side].start + 3
            out[quat:quat + 4] = rotations.slerp(a.vector[quat:quat + 4], b.vector[quat:quat + 4], s)
        return out.astype(np.float32)


def load_expert_config(path: str | Path | None = None) -> dict:
    with open(Path(path) if path else config_path("expert.yaml"), encoding="utf-8") as handle:
        return yaml.safe_load(handle) or {}


def plan_episode(task: TaskSpec, seed: int, start: np.ndarray,
                 config: dict | None = None) -> ScriptedPlan:
    """The expert's plan for one episode of ``task`` with ``seed``, from state ``start`` (64,)."""
    config = load_expert_config() if config is None else config
    if task.name not in config:
        raise NoExpertError(f"no scripted expert for task {task.name!r} (config/expert.yaml has "
                            f"{sorted(config)})")
    planners = {"multi_object_grasping": _pick_and_drop}
    if task.name not in planners:
        raise NoExpertError(f"config/expert.yaml lists {task.name!r} but no planner exists for it")
    return planners[task.name](task, seed, check_vector(start, what="start state").copy(),
                               config[task.name])


def _grasp_frame(cfg: dict, side: str) -> tuple[np.ndarray, np.ndarray]:
    """(hand rotation matrix in base_link, quaternion) of the side grasp for ``side``."""
    normal = np.asarray(cfg["palm_normal"], dtype=float)
    fingers = np.asarray(cfg["finger_direction"], dtype=float)
    fingers = fingers - normal * np.dot(fingers, normal) / np.dot(normal, normal)
    x, z = normal / np.linalg.norm(normal), fingers / np.linalg.norm(fingers)
    rot = np.column_stack([x, np.cross(z, x), z])
    if side == "right":
        rot = _MIRROR @ rot @ _MIRROR
    return rot, rotations.from_matrix(rot)


def _pick_and_drop(task: TaskSpec, seed: int, start: np.ndarray, cfg: dict) -> ScriptedPlan:
    """Each configured hand in turn: reach beside its object, move in, settle, close, lift,
    carry it over the drop point, open, and return to its start pose."""
    poses = object_poses(task, seed)
    top = float(task.table["height"])
    phases = cfg["phases"]
    open_hand, closed = (np.asarray(cfg[k], dtype=float) for k in ("open_hand", "closed_hand"))
    current = start.copy()
    for side in SIDES:                     # hands start open (home), not at the measured angles
        current[HAND_SLICES[side]] = open_hand
    waypoints = [Waypoint(0.0, pack(_parts(current)))]

    def go(duration: float, side: str, ee: np.ndarray | None = None,
           hand: np.ndarray | None = None) -> None:
        if ee is not None:
            current[EE_SLICES[side]] = ee
        if hand is not None:
            current[HAND_SLICES[side]] = hand
        waypoints.append(Waypoint(waypoints[-1].time_s + float(duration),
                                  pack(_parts(current))))

    for side, hand_cfg in (cfg.get("hands") or {}).items():
        if side not in SIDES:
            raise NoExpertError(f"expert hand {side!r} is not one of {SIDES}")
        mirror = _MIRROR if side == "right" else np.eye(3)   # the config describes the left hand
        rot, quat = _grasp_frame(cfg, side)
        offset = rot @ mirror @ np.asarray(cfg["grasp_point"], dtype=float)
        position, _ = poses[hand_cfg["object"]]
        grasp = position + [0.0, 0.0, top + float(hand_cfg.get("grasp_height", 0.0))]

        def ee_at(point: np.ndarray) -> np.ndarray:
            return np.concatenate([point - offset, quat])

        approach = mirror @ np.asarray(cfg["approach_offset"], dtype=float)
        drop = np.asarray(hand_cfg["drop"], dtype=float)
        home = start[EE_SLICES[side]].copy()
        go(phases["reach"], side, ee_at(grasp + approach), open_hand)
        go(phases["approach"], side, ee_at(grasp))
        go(phases["settle"], side)                 # let the arm arrive before the fingers close
        go(phases["close"], side, hand=closed)
        go(phases["lift"], side, ee_at(grasp + [0.0, 0.0, float(cfg["lift"])]))
        go(phases["carry"], side, ee_at(drop))
        go(phases["release"], side, hand=open_hand)
        go(phases["retreat"], side, home, open_hand)
    if len(waypoints) == 1:
        raise NoExpertError(f"config/expert.yaml: {task.name} lists no hands")
    return ScriptedPlan(waypoints)


def _parts(vector: np.ndarray) -> RobotVector:
    return RobotVector(vector[EE_SLICES["left"]], vector[EE_SLICES["right"]],
                       vector[HAND_SLICES["left"]], vector[HAND_SLICES["right"]])
