"""URDF of the STAR hand, converted from its generated MJCF (one description, two formats).

For URDF tools: dex-retargeting's benchmark, RViz, robot_state_publisher. Each MJCF body becomes
a link (its box, sphere and cylinder geoms as visuals, its inertial), each hinge a revolute joint, every other body
a fixed joint; the fingertip sites become fixed child links, and the passive-joint equalities
become ``<mimic>`` tags. Only what hand.py emits is supported: bodies with ``pos``/``quat``, at
most one hinge at the body origin, box, sphere and cylinder geoms; anything else raises.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from star_msgs_py.contract import check_side

from .hand import hand_mjcf

_FINGERTIPS = ("thumb", "index", "middle", "ring", "little")


def _floats(text: str | None, default: list[float]) -> np.ndarray:
    return np.array([float(v) for v in text.split()] if text else default, dtype=np.float64)


def _fmt(values) -> str:
    return " ".join(f"{float(v) + 0.0:.12g}" for v in np.atleast_1d(values))


def _origin(parent: ET.Element, pos: np.ndarray, rotation: np.ndarray | None = None) -> None:
    rpy = pin.rpy.matrixToRpy(rotation) if rotation is not None else np.zeros(3)
    ET.SubElement(parent, "origin", xyz=_fmt(pos), rpy=_fmt(rpy))


def _rotation(element: ET.Element) -> np.ndarray:
    unsupported = {"euler", "axisangle", "xyaxes", "zaxis"} & set(element.attrib)
    if unsupported:
        raise ValueError(f"MJCF {element.tag} {element.get('name')}: {sorted(unsupported)} "
                         "orientation is not supported by the URDF converter")
    w, x, y, z = _floats(element.get("quat"), [1.0, 0.0, 0.0, 0.0])
    return pin.Quaternion(w, x, y, z).normalized().matrix()


class _Converter:
    def __init__(self, side: str, mjcf: ET.Element):
        self.side = side
        self.robot = ET.Element("robot", name=f"star_hand_{side}")
        self.mimic = {j.get("joint1"): (j.get("joint2"), _floats(j.get("polycoef"), [0, 1]))
                      for j in mjcf.iter("equality") for j in j.iter("joint")}
        self.force = {a.get("joint"): _floats(a.get("forcerange"), [-1, 1])[1]
                      for a in mjcf.iter("position")}
        self.tips = {f"{side}_{f}_tip" for f in _FINGERTIPS}

    def link(self, body: ET.Element) -> None:
        link = ET.SubElement(self.robot, "link", name=body.get("name"))
        inertial = body.find("inertial")
        if inertial is not None:
            element = ET.SubElement(link, "inertial")
            _origin(element, _floats(inertial.get("pos"), [0, 0, 0]), _rotation(inertial))
            ET.SubElement(element, "mass", value=_fmt(float(inertial.get("mass"))))
            ixx, iyy, izz = _floats(inertial.get("diaginertia"), [0, 0, 0])
            ET.SubElement(element, "inertia", ixx=_fmt(ixx), iyy=_fmt(iyy), izz=_fmt(izz),
                          ixy="0", ixz="0", iyz="0")
        for geom in body.findall("geom"):
            kind = geom.get("type", "sphere")
            if kind not in ("box", "sphere", "cylinder"):
                raise ValueError(f"geom {geom.get('name')}: only box, sphere and cylinder geoms "
                                 "are converted")
            visual = ET.SubElement(link, "visual", name=geom.get("name"))
            _origin(visual, _floats(geom.get("pos"), [0, 0, 0]), _rotation(geom))
            size = _floats(geom.get("size"), [0, 0, 0])
            shape = ET.SubElement(visual, "geometry")
            if kind == "box":
                ET.SubElement(shape, "box", size=_fmt(2.0 * size))
            elif kind == "cylinder":     # both along their local z axis
                ET.SubElement(shape, "cylinder", radius=_fmt(size[0]), length=_fmt(2.0 * size[1]))
            else:
                ET.SubElement(shape, "sphere", radius=_fmt(size[0]))

    def joint(self, parent: ET.Element, body: ET.Element) -> None:
        hinges = body.findall("joint")
        if len(hinges) > 1:
            raise ValueError(f"body {body.get('name')} has {len(hinges)} joints; URDF takes one")
        if hinges:
            hinge = hinges[0]
            if hinge.get("type", "hinge") != "hinge" or np.any(_floats(hinge.get("pos"), [0, 0, 0])):
                raise ValueError(f"joint {hinge.get('name')}: only hinges at the body origin")
            name = hinge.get("name")
            joint = ET.SubElement(self.robot, "joint", name=name, type="revolute")
        else:
            joint = ET.SubElement(self.robot, "joint", name=f"{body.get('name')}_fixed", type="fixed")
        ET.SubElement(joint, "parent", link=parent.get("name"))
        ET.SubElement(joint, "child", link=body.get("name"))
        _origin(joint, _floats(body.get("pos"), [0, 0, 0]), _rotation(body))
        if hinges:
            ET.SubElement(joint, "axis", xyz=_fmt(_floats(hinge.get("axis"), [0, 0, 1])))
            lower, upper = _floats(hinge.get("range"), [0, 0])
            driver = self.mimic.get(name, (name, None))[0]
            ET.SubElement(joint, "limit", lower=_fmt(lower), upper=_fmt(upper),
                          effort=_fmt(self.force.get(driver, 1.0)), velocity="10")
            if name in self.mimic:
                driver, coef = self.mimic[name]
                if np.any(coef[2:]):
                    raise ValueError(f"coupling of {name} is not linear")
                ET.SubElement(joint, "mimic", joint=driver, multiplier=_fmt(coef[1]),
                              offset=_fmt(coef[0]))

    def tip_sites(self, body: ET.Element) -> None:
        for site in body.findall("site"):
            if site.get("name") in self.tips:
                joint = ET.SubElement(self.robot, "joint", name=f"{site.get('name')}_fixed",
                                      type="fixed")
                ET.SubElement(joint, "parent", link=body.get("name"))
                ET.SubElement(joint, "child", link=site.get("name"))
                _origin(joint, _floats(site.get("pos"), [0, 0, 0]), _rotation(site))
                ET.SubElement(self.robot, "link", name=site.get("name"))

    def walk(self, body: ET.Element) -> None:
        self.link(body)
        self.tip_sites(body)
        for child in body.findall("body"):
            self.joint(body, child)
            self.walk(child)


def hand_urdf(side: str) -> str:
    """URDF text of one hand, base link ``<side>_hand_base``, fingertip links ``<side>_<finger>_tip``."""
    check_side(side)
    mjcf = ET.fromstring(hand_mjcf(side).split("\n", 1)[1])
    converter = _Converter(side, mjcf)
    (base,) = mjcf.find("worldbody").findall("body")
    converter.walk(base)
    ET.indent(converter.robot)
    return ("<?xml version=\"1.0\"?>\n<!-- Generated by star-generate-description from "
            "config/robot/hand.yaml (via the hand MJCF). Do not edit. -->\n"
            + ET.tostring(converter.robot, encoding="unicode") + "\n")
