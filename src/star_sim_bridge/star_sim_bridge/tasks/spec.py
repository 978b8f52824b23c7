"""Task files (config/tasks/<name>.yaml) -> validated :class:`TaskSpec`.

A task file describes one scene and how its episode is judged::

    name: <file name>            instruction: <language instruction, published latched>
    table: {center: [x, y], half_size: [hx, hy], height: h}      # table top, base_link (m)
           # optional mat: {solref: [..], solimp: [..]}: MuJoCo contact softness of the top
    sequential: true|false       # true: subtask i counts only after subtask i-1 (paper)
    fixtures:                    # static furniture, z = height above the table top
      - {name, type: box, pos: [x, y, z], size: [hx, hy, hz]}
      - {name, type: container, pos, inner: [hx, hy], height, wall}   # open box; also a region
    regions: {<name>: {center: [x, y, z], half_size: [hx, hy, hz]}}  # for inside/outside
    objects:                     # free bodies
      - {name, mass, pos: [x, y, z], quat: [w, x, y, z], randomize: {x|y|yaw: [lo, hi]},
         damping: d,             # optional, on its free joint (rolling resistance stand-in)
         geoms: [{type, size, pos, quat, fromto, rgba, visual: bool,
                  friction: [slide, torsion, roll], condim: 3|4|6}]}   # MuJoCo contact
    permute: [object, ...]       # these objects take each other's places at random
    subtasks:                    # in the paper's order; success = every subtask completed
      - {name, all: [<condition>, ...]}   or   {name, any: [...]}
    # <condition>: {<predicate>: {args}} with a predicate of tasks/predicates.py, or
    # {all: [...]} / {any: [...]}.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from star_msgs_py.paths import config_dir

from .predicates import PREDICATES


class TaskSpecError(ValueError):
    """A task file is malformed; the message names the file and the problem."""


@dataclass(frozen=True)
class Region:
    """An axis-aligned box in base_link at reset (z above the table top)."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]


@dataclass(frozen=True)
class TaskSpec:
    name: str
    instruction: str
    table: dict
    sequential: bool
    objects: list[dict]
    fixtures: list[dict] = field(default_factory=list)
    regions: dict[str, Region] = field(default_factory=dict)
    permute: list[str] = field(default_factory=list)
    subtasks: list[dict] = field(default_factory=list)

    @property
    def subtask_names(self) -> tuple[str, ...]:
        return tuple(s["name"] for s in self.subtasks)


def task_dir() -> Path:
    return config_dir() / "tasks"


def available_tasks() -> list[str]:
    """Names of the task files in config/tasks/."""
    return sorted(p.stem for p in task_dir().glob("*.yaml"))


def load_task(name: str) -> TaskSpec:
    """Load and check config/tasks/<name>.yaml; unknown names list the known ones."""
    path = task_dir() / f"{name}.yaml"
    if not path.is_file():
        raise TaskSpecError(f"unknown task {name!r}; known tasks: {available_tasks()}")
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except yaml.YAMLError as exc:
        raise TaskSpecError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise TaskSpecError(f"{path}: a task file must be a mapping, got {type(doc).__name__}")
    try:
        return _parse(doc, path)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, TaskSpecError):
            raise
        raise TaskSpecError(f"{path}: malformed task file ({type(exc).__name__}: {exc})") from exc


def _parse(doc: dict, path: Path) -> TaskSpec:
    def fail(message: str) -> None:
        raise TaskSpecError(f"{path}: {message}")

    if doc.get("name") != path.stem:
        fail(f"name {doc.get('name')!r} must equal the file name {path.stem!r}")
    objects = list(doc["objects"])
    names = [o["name"] for o in objects]
    fixtures = list(doc.get("fixtures", []))
    regions = {k: Region(tuple(map(float, v["center"])), tuple(map(float, v["half_size"])))
               for k, v in doc.get("regions", {}).items()}
    for fixture in fixtures:
        if fixture["type"] == "container":
            x, y, z = map(float, fixture["pos"])
            hx, hy = map(float, fixture["inner"])
            half_h = float(fixture["height"]) / 2
            regions[fixture["name"]] = Region((x, y, z + half_h), (hx, hy, half_h))
        elif fixture["type"] != "box":
            fail(f"fixture {fixture['name']!r} has unknown type {fixture['type']!r}")
    for obj in objects:
        if not obj.get("geoms") or float(obj["mass"]) <= 0:
            fail(f"object {obj['name']!r} needs geoms and a positive mass")
        unknown = set(obj.get("randomize", {})) - {"x", "y", "yaw"}
        if unknown:
            fail(f"object {obj['name']!r}: can randomize x, y, yaw, not {sorted(unknown)}")
    permute = list(doc.get("permute", []))
    if set(permute) - set(names):
        fail(f"permute names unknown objects {sorted(set(permute) - set(names))}")
    subtasks = list(doc["subtasks"])
    if not subtasks:
        fail("a task needs at least one subtask")
    for subtask in subtasks:
        conditions = {k: v for k, v in subtask.items() if k != "name"}
        if set(conditions) not in ({"all"}, {"any"}):
            fail(f"subtask {subtask.get('name')!r} needs exactly one of 'all' or 'any'")
        _check_condition(conditions, names, regions, fail)
    return TaskSpec(name=doc["name"], instruction=str(doc["instruction"]), table=dict(doc["table"]),
                    sequential=bool(doc["sequential"]), objects=objects, fixtures=fixtures,
                    regions=regions, permute=permute, subtasks=subtasks)


def _check_condition(condition: dict, objects: list[str], regions: dict, fail) -> None:
    if len(condition) != 1:
        fail(f"a condition has exactly one key, got {sorted(condition)}")
    (key, value), = condition.items()
    if key in ("all", "any"):
        for item in value:
            _check_condition(item, objects, regions, fail)
        return
    if key not in PREDICATES:
        fail(f"unknown predicate {key!r}; known: {sorted(PREDICATES)}")
    for ref in [value.get("object")] + list(value.get("objects", [])):
        if ref is not None and ref not in objects:
            fail(f"predicate {key!r} names unknown object {ref!r}")
    if "region" in value and value["region"] not in regions:
        fail(f"predicate {key!r} names unknown region {value['region']!r}")
