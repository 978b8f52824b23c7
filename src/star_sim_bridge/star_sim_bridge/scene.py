"""A task scene: the robot's MJCF (config/robot/star_robot.xml) plus floor, light, table,
fixtures and the task's free objects. The robot file is read as is, so the sim runs exactly
the description pinocchio reads."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from star_msgs_py.robot_description import robot_model_path

from .description.collision import FLOOR, OBJECT, VISUAL
from .tasks.spec import TaskSpec

TABLE_THICKNESS = 0.03


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.atleast_1d(values))


def scene_mjcf(task: TaskSpec | None, timestep: float, solref=(0.004, 1.0),
               solimp=(0.95, 0.99, 0.001, 0.5, 2.0)) -> str:
    """MJCF text of the robot in the task's scene (``task=None``: robot and floor only), every
    geom with contact softness ``solref``/``solimp``."""
    root = ET.parse(robot_model_path()).getroot()
    root.find("option").set("timestep", repr(float(timestep)))
    default = ET.Element("default")
    ET.SubElement(default, "geom", solref=_fmt(solref), solimp=_fmt(solimp))
    root.insert(list(root).index(root.find("option")) + 1, default)
    visual = root.find("visual")
    ET.SubElement(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.45 0.45 0.45",
                  specular="0.1 0.1 0.1")
    world = root.find("worldbody")
    ET.SubElement(world, "light", name="sun", pos="0.5 -0.5 3.0", dir="-0.1 0.2 -1",
                  directional="true", diffuse="0.6 0.6 0.6", castshadow="true")
    ET.SubElement(world, "geom", name="floor", type="plane", size="5 5 0.1",
                  rgba="0.72 0.72 0.7 1", group="0", **FLOOR)
    if task is not None:
        _table(world, task.table)
        top = float(task.table["height"])
        for fixture in task.fixtures:
            _fixture(world, fixture, top)
        for obj in task.objects:
            _object(world, obj, top)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _table(world: ET.Element, table: dict) -> None:
    (cx, cy), (hx, hy), height = table["center"], table["half_size"], float(table["height"])
    mat = table.get("mat")
    softness = {} if not mat else {"solref": _fmt(mat["solref"]), "solimp": _fmt(mat["solimp"]),
                                   "solmix": "1000"}     # the mat's softness wins every contact
    ET.SubElement(world, "geom", name="table_top", type="box",
                  size=_fmt([hx, hy, TABLE_THICKNESS / 2]),
                  pos=_fmt([cx, cy, height - TABLE_THICKNESS / 2]), rgba="0.55 0.42 0.3 1",
                  friction="0.8 0.005 0.0001", **softness, **OBJECT)
    leg = (height - TABLE_THICKNESS) / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            ET.SubElement(world, "geom", type="box", size=_fmt([0.025, 0.025, leg]),
                          pos=_fmt([cx + sx * (hx - 0.04), cy + sy * (hy - 0.04), leg]),
                          rgba="0.4 0.3 0.22 1", **VISUAL)


def _fixture(world: ET.Element, fixture: dict, top: float) -> None:
    rgba = _fmt(fixture.get("rgba", [0.45, 0.45, 0.5, 1]))
    x, y, z = (float(v) for v in fixture["pos"])
    if fixture["type"] == "box":
        ET.SubElement(world, "geom", name=fixture["name"], type="box", size=_fmt(fixture["size"]),
                      pos=_fmt([x, y, top + z]), rgba=rgba, **OBJECT)
        return
    # container: an open box of five walls standing on (x, y, z above the table top)
    hx, hy = (float(v) for v in fixture["inner"])
    height, wall = float(fixture["height"]), float(fixture["wall"])
    base = top + z
    walls = {"bottom": ([hx + wall, hy + wall, wall / 2], [x, y, base + wall / 2]),
             "front": ([wall / 2, hy + wall, height / 2], [x - hx - wall / 2, y, base + height / 2]),
             "back": ([wall / 2, hy + wall, height / 2], [x + hx + wall / 2, y, base + height / 2]),
             "left": ([hx, wall / 2, height / 2], [x, y + hy + wall / 2, base + height / 2]),
             "right": ([hx, wall / 2, height / 2], [x, y - hy - wall / 2, base + height / 2])}
    for part, (size, pos) in walls.items():
        ET.SubElement(world, "geom", name=f"{fixture['name']}_{part}", type="box", size=_fmt(size),
                      pos=_fmt(pos), rgba=rgba, **OBJECT)


def _object(world: ET.Element, obj: dict, top: float) -> None:
    x, y, z = (float(v) for v in obj["pos"])
    body = ET.SubElement(world, "body", name=obj["name"], pos=_fmt([x, y, top + z]),
                         quat=_fmt(obj.get("quat", [1, 0, 0, 0])))
    # ``damping`` (N s/m and N m s/rad on the free joint) stands in for the rolling resistance
    # MuJoCo's point contacts lack: a rounded object set down rocks to rest instead of for ever.
    ET.SubElement(body, "joint", name=f"{obj['name']}_free", type="free",
                  damping=_fmt(float(obj.get("damping", 0.0))))
    massive = True   # the first collision geom carries the mass (and so the inertia)
    for geom in obj["geoms"]:
        attrs = {"type": geom["type"], "size": _fmt(geom["size"]),
                 "rgba": _fmt(geom.get("rgba", [0.7, 0.7, 0.7, 1]))}
        for key in ("pos", "quat", "fromto", "friction", "condim"):
            if key in geom:
                attrs[key] = _fmt(geom[key])
        if geom.get("visual", False):
            attrs.update(VISUAL, mass="0")
        else:
            attrs.update(OBJECT, mass=_fmt(obj["mass"]) if massive else "0")
            massive = False
        ET.SubElement(body, "geom", **attrs)
