"""Generate the skeleton-glove URDFs (config/glove/skeleton_glove_<side>.urdf) from glove.yaml.

    python -m star_teleop.glove.urdf            # write both files
    python -m star_teleop.glove.urdf --check    # exit 1 if a committed file is stale

The left glove mirrors the right through the wrist's x-z plane (positions p -> M p, rotations
R -> M R M, joint axes a -> -M a with M = diag(1, -1, 1)), so the same encoder angle gives the
mirrored motion, exactly as the robot hand description does.
"""
from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import yaml

from star_msgs_py.contract import SIDES, check_side
from star_msgs_py.paths import config_dir, config_path

FINGERS = ("index", "middle", "ring", "little")
_MIRROR = np.diag([1.0, -1.0, 1.0])


def urdf_file_name(side: str) -> str:
    return f"skeleton_glove_{side}.urdf"


def _fmt(values) -> str:
    return " ".join(f"{float(v) + 0.0:.9g}" for v in np.atleast_1d(values))


class _GloveUrdf:
    """Builds one side's URDF tree."""

    def __init__(self, side: str, spec: dict):
        self.side, self.spec = side, spec
        self.mirror = side == "left"
        self.root = ET.Element("robot", name=f"skeleton_glove_{side}")
        self.link("wrist")

    def name(self, local: str) -> str:
        return f"{self.side}_glove_{local}"

    def link(self, local: str) -> None:
        ET.SubElement(self.root, "link", name=self.name(local))

    def joint(self, local: str, parent: str, child: str, xyz, rotation=None, axis=None,
              limits=None) -> None:
        xyz = np.asarray(xyz, dtype=float)
        rotation = np.eye(3) if rotation is None else rotation
        if self.mirror:
            xyz, rotation = _MIRROR @ xyz, _MIRROR @ rotation @ _MIRROR
        kind = "fixed" if axis is None else "revolute"
        joint = ET.SubElement(self.root, "joint", name=self.name(local), type=kind)
        ET.SubElement(joint, "parent", link=self.name(parent))
        ET.SubElement(joint, "child", link=self.name(child))
        ET.SubElement(joint, "origin", xyz=_fmt(xyz), rpy=_fmt(pin.rpy.matrixToRpy(rotation)))
        if axis is not None:
            axis = np.asarray(axis, dtype=float)
            ET.SubElement(joint, "axis", xyz=_fmt(-_MIRROR @ axis if self.mirror else axis))
            ET.SubElement(joint, "limit", lower=_fmt(limits[0]), upper=_fmt(limits[1]),
                          effort="1", velocity="10")
        self.link(child)

    def chain(self, prefix: str, parent: str, joints: list[tuple[str, list[float], tuple]],
              phalanges: list[float], thickness: float, pad_from_end: float) -> None:
        """Flexion joints along z, one phalanx each, then the fingertip frame on the last pad."""
        offsets = [0.0] + list(phalanges[:-1])
        for (joint, axis, limits), length, link in zip(joints, offsets, _phalanx_names(prefix, len(joints))):
            self.joint(f"{prefix}_{joint}", parent, link, [0, 0, length], axis=axis, limits=limits)
            parent = link
        self.joint(f"{prefix}_tip_joint", parent, f"{prefix}_tip",
                   [thickness / 2, 0.0, phalanges[-1] - pad_from_end])

    def build(self) -> str:
        fingers, thumb = self.spec["fingers"], self.spec["thumb"]
        lim = fingers["limits"]
        for finger in FINGERS:
            f = fingers[finger]
            sign = -1.0 if finger in ("index", "middle") else 1.0   # away from the middle finger
            self.joint(f"{finger}_abduction", "wrist", f"{finger}_knuckle", f["base"],
                       axis=[sign, 0, 0], limits=lim["abduction"])
            self.chain(finger, f"{finger}_knuckle",
                       [("mcp", [0, 1, 0], lim["mcp"]), ("pip", [0, 1, 0], lim["pip"]),
                        ("dip", [0, 1, 0], lim["dip"])],
                       f["phalanges"], fingers["thickness"], fingers["pad_from_end"])
        tl = thumb["limits"]
        # Rest: tilted from +z toward +y (the thumb side), then pronated about its own long axis
        # so that the pad (+x of the thumb frames) faces the index side, as a human thumb lies.
        # With -90 deg the frame's y is the palm normal (+x of the wrist): CMC flexion about it
        # swings the thumb across the palm, toward its pad; palmar abduction about -x (the pad
        # normal) lifts it out of the palm plane toward +x.
        rest = (pin.rpy.rpyToMatrix(-math.radians(thumb["direction_deg"]), 0.0, 0.0)
                @ pin.rpy.rpyToMatrix(0.0, 0.0, math.radians(thumb.get("pronation_deg", 0.0))))
        self.joint("thumb_cmc_abduction", "wrist", "thumb_trapezium", thumb["base"], rest,
                   axis=[-1, 0, 0], limits=tl["cmc_abduction"])
        self.joint("thumb_cmc_flexion", "thumb_trapezium", "thumb_cmc", [0, 0, 0],
                   axis=[0, 1, 0], limits=tl["cmc_flexion"])
        self.chain("thumb", "thumb_cmc",
                   [("cmc_rotation", [0, 0, -1], tl["cmc_rotation"]), ("mcp", [0, 1, 0], tl["mcp"]),
                    ("ip", [0, 1, 0], tl["ip"])],
                   thumb["phalanges"], thumb["thickness"], thumb["pad_from_end"])
        ET.indent(self.root)
        header = ("<?xml version=\"1.0\"?>\n<!-- Generated by `python -m star_teleop.glove.urdf` "
                  "from config/glove/glove.yaml. Do not edit. -->\n")
        return header + ET.tostring(self.root, encoding="unicode") + "\n"


def _phalanx_names(prefix: str, count: int) -> list[str]:
    names = ["metacarpal", "proximal", "distal"] if prefix == "thumb" else ["proximal", "middle", "distal"]
    return [f"{prefix}_{n}" for n in names[:count]]


def glove_urdf(side: str, spec: dict | None = None) -> str:
    """URDF text of one side's glove."""
    check_side(side)
    if spec is None:
        with open(config_path("glove", "glove.yaml"), encoding="utf-8") as handle:
            spec = yaml.safe_load(handle)
    return _GloveUrdf(side, spec).build()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m star_teleop.glove.urdf", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = parser.parse_args(argv)
    stale = []
    for side in SIDES:
        path, text = config_dir() / "glove" / urdf_file_name(side), glove_urdf(side)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print(f"stale glove URDFs (run python -m star_teleop.glove.urdf): {stale}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
