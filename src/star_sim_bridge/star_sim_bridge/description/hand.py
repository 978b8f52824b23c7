"""MJCF of the STAR tactile hand, generated from config/robot/hand.yaml and config/taxels.yaml.

The right hand is built directly; the left hand is its mirror image through the hand's x-z
plane (positions p -> M p, body rotations R -> M R M, joint axes a -> -M a with M = diag(1,-1,1)),
so the same joint angle gives the mirrored motion and the same taxel order on both hands.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from star_msgs_py import rotations
from star_msgs_py.contract import HAND_ACTUATED_JOINTS, check_side, hand_frame
from star_msgs_py.paths import config_path
from star_msgs_py.taxels import Region, TaxelLayout

from .collision import ROBOT, VISUAL

FINGERS = ("index", "middle", "ring", "little")
_MIRROR = np.diag([1.0, -1.0, 1.0])


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.atleast_1d(values))


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    """Rotation matrix about the x (0), y (1) or z (2) axis."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i] = r[j, j] = c
    r[i, j], r[j, i] = -s, s
    return r


def _box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    """Diagonal inertia of a solid box with full edge lengths ``size``."""
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


@dataclass
class HandParts:
    """The pieces of one hand to splice into a robot model."""

    body: ET.Element                      # <body name="<side>_hand_base"> ... </body>
    actuators: list[ET.Element] = field(default_factory=list)
    equalities: list[ET.Element] = field(default_factory=list)
    sensors: list[ET.Element] = field(default_factory=list)
    taxel_sites: list[str] = field(default_factory=list)   # canonical taxel order
    fingertip_sites: dict[str, str] = field(default_factory=dict)


class HandBuilder:
    """Builds the MJCF elements of one hand (right, or mirrored left)."""

    def __init__(self, side: str, spec: dict, layout: TaxelLayout):
        self.side = side
        self.spec = spec
        self.layout = layout
        self.mirror = side == "left"
        self.pad_thickness = float(spec["pad_thickness"])
        self.parts: HandParts | None = None
        self._taxels: dict[int, ET.Element] = {}

    # -- frame helpers ------------------------------------------------------------------------
    def name(self, local: str) -> str:
        return f"{self.side}_{local}"

    def pos(self, p) -> str:
        p = np.asarray(p, dtype=float)
        return _fmt(_MIRROR @ p if self.mirror else p)

    def axis(self, a) -> str:
        a = np.asarray(a, dtype=float)
        return _fmt(-_MIRROR @ a if self.mirror else a)

    def quat(self, rotation: np.ndarray) -> str:
        """MJCF quaternion (w x y z) of a right-hand body rotation; mirrored: M R M."""
        r = _MIRROR @ rotation @ _MIRROR if self.mirror else rotation
        xyzw = rotations.from_matrix(r)
        return _fmt([xyzw[3], *xyzw[:3]])

    # -- elements -----------------------------------------------------------------------------
    def body(self, parent: ET.Element, local: str, pos, mass: float, size, **attrs) -> ET.Element:
        body = ET.SubElement(parent, "body", name=self.name(local), pos=self.pos(pos), **attrs)
        size = np.asarray(size, dtype=float)
        ET.SubElement(body, "inertial", pos=self.pos([0, 0, size[2] / 2]), mass=_fmt(mass),
                      diaginertia=_fmt(_box_inertia(mass, size)))
        return body

    def joint(self, body: ET.Element, local: str, axis, rng) -> None:
        ET.SubElement(body, "joint", name=self.name(local), type="hinge", axis=self.axis(axis),
                      range=_fmt(rng), damping=_fmt(self.spec["actuator"]["damping"]),
                      limited="true")

    def link_geom(self, body: ET.Element, local: str, size, length: float) -> None:
        """The phalanx/palm solid: a box from z=0 to z=length."""
        half = np.array([size[0] / 2, size[1] / 2, length / 2])
        ET.SubElement(body, "geom", name=self.name(local), type="box", size=_fmt(half),
                      pos=self.pos([0, 0, length / 2]), rgba="0.75 0.75 0.78 1", group="1",
                      **ROBOT)

    def tip_geom(self, body: ET.Element, local: str, size, length: float) -> None:
        """A distal phalanx: a box ending in a hemisphere, as real fingertips are round. A square
        end's edges stuck out 15 mm below the pad centre in a pinch and stopped the fingers
        above a small object on a table; the round tip lets the last taxel rows reach it."""
        radius = min(size[0], size[1]) / 2
        self.link_geom(body, local, size, length - radius)
        ET.SubElement(body, "geom", name=self.name(f"{local}_tip"), type="sphere",
                      size=_fmt(radius), pos=self.pos([0, 0, length - radius]),
                      rgba="0.75 0.75 0.78 1", group="1", **ROBOT)

    def pad(self, body: ET.Element, region: Region, face_x: float, z_center: float,
            width: float) -> None:
        """A tactile pad on the link's +x face with one taxel per taxel of ``region``.

        The pad box is only drawn. Each taxel is a sphere collision geom whose cap stands
        ``taxel_protrusion`` above the pad surface, inside a box site carrying the touch sensor:
        every taxel gets its own contact, so a pressed object loads the taxels under it (one
        pad geom would give MuJoCo contact points only at the corners of the contact patch).
        """
        pitch_row, pitch_col = region.pitch_m
        length = region.rows * pitch_row
        half = np.array([self.pad_thickness / 2, width / 2, length / 2])
        surface_x = face_x + self.pad_thickness
        ET.SubElement(body, "geom", name=self.name(f"{region.name}_pad"), type="box",
                      size=_fmt(half), pos=self.pos([face_x + self.pad_thickness / 2, 0.0, z_center]),
                      rgba="0.15 0.15 0.18 1", group="1", **VISUAL)
        start = self.layout.region_slice(region.name).start
        site_half = [self.pad_thickness / 2 + 0.001, 0.45 * pitch_col, 0.45 * pitch_row]
        radius = 0.5 * min(pitch_row, pitch_col)
        protrusion = float(self.spec["taxel_protrusion"])
        for r in range(region.rows):
            for c in range(region.cols):
                index = start + r * region.cols + c
                z = z_center + ((region.rows - 1) / 2 - r) * pitch_row   # row 0 distal
                y = ((region.cols - 1) / 2 - c) * pitch_col               # col 0 thumb side
                name = self.name(f"taxel_{index:03d}")
                site = ET.Element("site", name=name, type="box", size=_fmt(site_half),
                                  pos=self.pos([face_x + self.pad_thickness / 2 + 0.0005, y, z]),
                                  rgba="0.9 0.3 0.2 0.4", group="3")
                body.append(site)
                ET.SubElement(body, "geom", name=f"{name}_skin", type="sphere", size=_fmt(radius),
                              pos=self.pos([surface_x + protrusion - radius, y, z]),
                              friction=_fmt(self.spec["skin_friction"]),
                              rgba="0.2 0.2 0.25 1", group="3", **ROBOT)
                self._taxels[index] = site

    def tip_site(self, body: ET.Element, finger: str, face_x: float, z: float) -> None:
        """Fingertip frame for retargeting: on the distal pad, z along the finger, x the pad normal."""
        name = self.name(f"{finger}_tip")
        ET.SubElement(body, "site", name=name, pos=self.pos([face_x + self.pad_thickness, 0.0, z]),
                      size="0.003", rgba="0.1 0.8 0.1 1", group="2")
        self.parts.fingertip_sites[finger] = name

    # -- the hand -----------------------------------------------------------------------------
    def build(self) -> HandParts:
        spec, regions = self.spec, {r.name: r for r in self.layout.regions}
        base = ET.Element("body", name=hand_frame(self.side))
        ET.SubElement(base, "inertial", pos="0 0 0", mass="0.05", diaginertia="1e-5 1e-5 1e-5")
        self.parts = HandParts(body=base)
        palm_spec = spec["palm"]
        palm_size = np.asarray(palm_spec["size"], dtype=float)
        palm = self.body(base, "palm", [0, 0, 0], palm_spec["mass"], palm_size)
        self.link_geom(palm, "palm_geom", palm_size[:2], palm_size[2])
        palm_region = regions["palm"]
        self.pad(palm, palm_region, palm_size[0] / 2, 0.045, palm_region.cols * palm_region.pitch_m[1])
        for finger in FINGERS:
            self.finger(palm, finger, regions)
        self.thumb(palm, regions)
        self.actuators_and_couplings()
        self.parts.taxel_sites = [self._taxels[i].get("name") for i in range(self.layout.num_taxels)]
        self.parts.sensors = [ET.Element("touch", name=name, site=name) for name in self.parts.taxel_sites]
        return self.parts

    def finger(self, palm: ET.Element, finger: str, regions: dict[str, Region]) -> None:
        f = self.spec["fingers"][finger]
        mass = self.spec["fingers"]["phalanx_mass"]
        size = np.array([f["thickness"], f["width"], 0.0])
        ranges = self.spec["actuated"]
        base = np.asarray(f["base"], dtype=float)
        parent = palm
        if finger == "little":
            # Palm-cupping metacarpal joint at the little-finger edge, about the hand's z axis.
            pivot = np.array([0.0, base[1] + 0.010, 0.045])
            parent = self.body(palm, "little_metacarpal", pivot, 0.02, [0.02, 0.02, 0.02])
            coupling = self.spec["passive"]["little_metacarpal"]
            self.joint(parent, "little_metacarpal", [0, 0, 1],
                       np.array(ranges[coupling["driver"]]) * coupling["ratio"])
            base = base - pivot
        if finger != "middle":
            sign = -1.0 if finger == "index" else 1.0   # positive spreads away from the middle
            parent = self.body(parent, f"{finger}_knuckle", base, 0.01, [0.01, 0.01, 0.01])
            self.joint(parent, f"{finger}_abduction", [sign, 0, 0], ranges[f"{finger}_abduction"])
            base = np.zeros(3)
        proximal = self.body(parent, f"{finger}_proximal", base, mass, size + [0, 0, f["proximal"]])
        self.joint(proximal, f"{finger}_mcp", [0, 1, 0], ranges[f"{finger}_mcp"])
        self.link_geom(proximal, f"{finger}_proximal_geom", size[:2], f["proximal"])
        face = f["thickness"] / 2
        region = regions[f"{finger}_proximal"]
        self.pad(proximal, region, face, f["proximal"] / 2, f["width"] * 0.85)
        distal = self.body(proximal, f"{finger}_distal", [0, 0, f["proximal"]], mass,
                           size + [0, 0, f["distal"]])
        coupling = self.spec["passive"][f"{finger}_pip"]
        self.joint(distal, f"{finger}_pip", [0, 1, 0],
                   np.array(ranges[coupling["driver"]]) * coupling["ratio"])
        self.tip_geom(distal, f"{finger}_distal_geom", size[:2], f["distal"])
        middle, tip = regions[f"{finger}_middle"], regions[f"{finger}_distal"]
        middle_len = middle.rows * middle.pitch_m[0]
        tip_len = tip.rows * tip.pitch_m[0]
        gap = max(0.0, f["distal"] - middle_len - tip_len - 0.004) / 2
        self.pad(distal, middle, face, 0.002 + gap / 2 + middle_len / 2, f["width"] * 0.85)
        tip_center = f["distal"] - 0.002 - tip_len / 2
        self.pad(distal, tip, face, tip_center, f["width"] * 0.85)
        self.tip_site(distal, finger, face, tip_center)

    def thumb(self, palm: ET.Element, regions: dict[str, Region]) -> None:
        t = self.spec["thumb"]
        ranges = self.spec["actuated"]
        size = np.array([t["thickness"], t["width"], 0.0])
        # Opposition: the roll turns the whole thumb about the palm's long axis (hand z), from
        # beside the palm to in front of it, facing the fingers.
        base = self.body(palm, "thumb_base", t["base"], 0.02, [0.02, 0.02, 0.02])
        self.joint(base, "thumb_cmc_roll", [0, 0, -1], ranges["thumb_cmc_roll"])
        # Rest direction: tilted from +z toward +y (the thumb side); then pronated about its own
        # long axis, so that in opposition the pad faces the finger pads (an opposed pinch).
        tilt = _axis_rotation(0, -math.radians(t["direction_deg"]))
        pronation = _axis_rotation(2, math.radians(t.get("pronation_deg", 0.0)))
        metacarpal = self.body(base, "thumb_metacarpal", [0, 0, 0], t["mass"],
                               size + [0, 0, t["metacarpal"]], quat=self.quat(tilt @ pronation))
        self.joint(metacarpal, "thumb_cmc_yaw", [1, 0, 0], ranges["thumb_cmc_yaw"])
        self.link_geom(metacarpal, "thumb_metacarpal_geom", size[:2], t["metacarpal"])
        proximal = self.body(metacarpal, "thumb_proximal", [0, 0, t["metacarpal"]], t["mass"],
                             size + [0, 0, t["proximal"]])
        self.joint(proximal, "thumb_mcp", [0, 1, 0], ranges["thumb_mcp"])
        self.link_geom(proximal, "thumb_proximal_geom", size[:2], t["proximal"])
        face = t["thickness"] / 2
        self.pad(proximal, regions["thumb_proximal"], face, t["proximal"] / 2, t["width"] * 0.85)
        distal = self.body(proximal, "thumb_distal", [0, 0, t["proximal"]], t["mass"],
                           size + [0, 0, t["distal"]])
        coupling = self.spec["passive"]["thumb_ip"]
        self.joint(distal, "thumb_ip", [0, 1, 0],
                   np.array(ranges[coupling["driver"]]) * coupling["ratio"])
        self.tip_geom(distal, "thumb_distal_geom", size[:2], t["distal"])
        tip = regions["thumb_distal"]
        tip_center = t["distal"] - 0.002 - tip.rows * tip.pitch_m[0] / 2
        self.pad(distal, tip, face, tip_center, t["width"] * 0.85)
        self.tip_site(distal, "thumb", face, tip_center)

    def actuators_and_couplings(self) -> None:
        act = self.spec["actuator"]
        for joint in HAND_ACTUATED_JOINTS:
            self.parts.actuators.append(ET.Element(
                "position", name=self.name(joint), joint=self.name(joint), kp=_fmt(act["kp"]),
                ctrlrange=_fmt(self.spec["actuated"][joint]), ctrllimited="true",
                forcerange=_fmt([-act["force_limit"], act["force_limit"]]), forcelimited="true"))
        for passive, coupling in self.spec["passive"].items():
            self.parts.equalities.append(ET.Element(
                "joint", name=self.name(f"{passive}_coupling"), joint1=self.name(passive),
                joint2=self.name(coupling["driver"]),
                polycoef=_fmt([0.0, coupling["ratio"], 0.0, 0.0, 0.0]),
                solref="0.005 1"))


def load_hand_spec(path: str | Path | None = None) -> dict:
    with open(path or config_path("robot", "hand.yaml"), encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def hand_parts(side: str, spec: dict | None = None, layout: TaxelLayout | None = None) -> HandParts:
    """The MJCF elements of one hand (body tree, actuators, couplings, touch sensors)."""
    check_side(side)
    return HandBuilder(side, spec or load_hand_spec(), layout or TaxelLayout.from_yaml()).build()


def hand_mjcf(side: str) -> str:
    """A standalone MJCF of one hand with its base fixed at the world origin (teleop, tests)."""
    parts = hand_parts(side)
    root = ET.Element("mujoco", model=f"star_hand_{side}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep="0.002", integrator="implicitfast")
    world = ET.SubElement(root, "worldbody")
    world.append(parts.body)
    ET.SubElement(root, "actuator").extend(parts.actuators)
    ET.SubElement(root, "equality").extend(parts.equalities)
    ET.SubElement(root, "sensor").extend(parts.sensors)
    ET.indent(root)
    header = (f"<!-- Generated by star-generate-description from config/robot/hand.yaml and "
              f"config/taxels.yaml. Do not edit. -->\n")
    return header + ET.tostring(root, encoding="unicode") + "\n"
