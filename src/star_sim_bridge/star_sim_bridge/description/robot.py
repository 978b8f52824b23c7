"""MJCF of the whole STAR robot, generated from config/robot/robot.yaml and the hand.

The right arm is built from the spec and the left arm is its mirror image through the x-z
plane (positions p -> M p, hinge axes a -> -M a, M = diag(1, -1, 1)), exactly as the hands are,
so the same joint angle gives the mirrored motion. Link inertias come from MuJoCo's own
geom-based computation and are written out as explicit ``<inertial>`` elements, so pinocchio
reads the same masses and inertias as MuJoCo.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import yaml

from star_msgs_py import rotations
from star_msgs_py.contract import BASE_FRAME, CAMERAS, SIDES, check_side
from star_msgs_py.paths import config_path

from .collision import ROBOT, VISUAL
from .hand import hand_parts

_MIRROR = np.diag([1.0, -1.0, 1.0])
BASE_JOINTS: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
ARM_JOINTS: tuple[str, ...] = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch",
                               "wrist_yaw", "wrist_pitch", "wrist_roll")


def arm_joint_names(side: str) -> list[str]:
    """The 7 joints of one arm, shoulder to wrist (the joints IK moves for ``ee_command``)."""
    check_side(side)
    return [f"{side}_{joint}" for joint in ARM_JOINTS]


def camera_site(camera: str) -> str:
    """Site on the camera's optical frame (ROS convention: z forward, x right, y down)."""
    return CAMERAS[camera].frame_id


def load_robot_spec(path: str | Path | None = None) -> dict:
    with open(path or config_path("robot", "robot.yaml"), encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.atleast_1d(values))


def _mjcf_quat(matrix: np.ndarray) -> str:
    """MJCF quaternion (w x y z) of a rotation matrix."""
    x, y, z, w = rotations.from_matrix(matrix)
    return _fmt([w, x, y, z])


def _frame_from_axes(xaxis, zaxis) -> np.ndarray:
    """Rotation whose columns are the given x and z axes (and y = z cross x)."""
    x = np.asarray(xaxis, dtype=float) / np.linalg.norm(xaxis)
    z = np.asarray(zaxis, dtype=float) / np.linalg.norm(zaxis)
    return np.column_stack([x, np.cross(z, x), z])


def _camera_frames(look, up) -> tuple[np.ndarray, np.ndarray]:
    """(MuJoCo camera frame, ROS optical frame) for a camera looking along ``look``.

    MuJoCo cameras look along their -z with y up in the image; the optical frame has z
    forward, x right, y down.
    """
    forward = np.asarray(look, dtype=float) / np.linalg.norm(look)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    optical = np.column_stack([right, down, forward])
    mujoco_cam = np.column_stack([right, -down, -forward])
    return mujoco_cam, optical


class RobotBuilder:
    """Builds the robot's MJCF tree from the spec."""

    def __init__(self, spec: dict):
        self.spec = spec
        self.actuators: list[ET.Element] = []
        self.equalities: list[ET.Element] = []
        self.sensors: list[ET.Element] = []
        self.sized_links: list[str] = []   # bodies whose inertia MuJoCo computes from geoms

    # -- elements -----------------------------------------------------------------------------
    def link(self, parent: ET.Element, entry: dict, prefix: str = "", mirror: bool = False) -> ET.Element:
        """One chain entry: a body at ``pos`` with its hinge joint, servo and link geom."""
        m = _MIRROR if mirror else np.eye(3)
        spec = entry["link"]
        name = f"{prefix}{spec.get('name', entry['joint'] + '_link')}"
        body = ET.SubElement(parent, "body", name=name, pos=_fmt(m @ np.asarray(entry["pos"], float)))
        axis = np.asarray(entry["axis"], float)
        self.joint(body, entry, prefix, -m @ axis if mirror else axis)
        self.geom(body, name, spec, m)
        self.sized_links.append(name)
        return body

    def joint(self, body: ET.Element, entry: dict, prefix: str, axis: np.ndarray) -> None:
        """A limited hinge in ``body`` and the position servo that drives it."""
        joint = f"{prefix}{entry['joint']}"
        ET.SubElement(body, "joint", name=joint, type="hinge", axis=_fmt(axis),
                      range=_fmt(entry["range"]), armature=_fmt(entry["armature"]), limited="true")
        self.actuators.append(ET.Element(
            "position", name=joint, joint=joint, kp=_fmt(entry["kp"]), kv=_fmt(entry["kv"]),
            ctrlrange=_fmt(entry["range"]), ctrllimited="true",
            forcerange=_fmt([-entry["force"], entry["force"]]), forcelimited="true"))

    @staticmethod
    def geom(body: ET.Element, name: str, spec: dict, m: np.ndarray) -> None:
        attrs = dict(name=f"{name}_geom", mass=_fmt(spec["mass"]), rgba="0.55 0.57 0.62 1",
                     group="1", **ROBOT)
        if "capsule" in spec:
            c = spec["capsule"]
            ends = np.concatenate([m @ np.asarray(c["from"], float), m @ np.asarray(c["to"], float)])
            ET.SubElement(body, "geom", type="capsule", fromto=_fmt(ends), size=_fmt(c["radius"]),
                          **attrs)
        else:
            b = spec["box"]
            ET.SubElement(body, "geom", type="box", size=_fmt(b["size"]),
                          pos=_fmt(m @ np.asarray(b["pos"], float)), **attrs)

    def camera(self, body: ET.Element, name: str, mount: dict, mirror: bool = False) -> None:
        """A MuJoCo camera with native intrinsics, plus a site on its ROS optical frame."""
        m = _MIRROR if mirror else np.eye(3)
        cam = CAMERAS[name]
        cam_frame, optical = _camera_frames(m @ np.asarray(mount["look"], float),
                                            m @ np.asarray(mount["up"], float))
        pos = _fmt(m @ np.asarray(mount["pos"], float))
        pixel = 3e-6   # nominal pixel pitch; only the focal length in pixels matters
        ET.SubElement(body, "camera", name=name, pos=pos, quat=_mjcf_quat(cam_frame),
                      resolution=f"{cam.width} {cam.height}",
                      sensorsize=_fmt([cam.width * pixel, cam.height * pixel]),
                      focalpixel=_fmt([mount["focal_px"], mount["focal_px"]]),
                      principalpixel="0 0")
        ET.SubElement(body, "site", name=camera_site(name), pos=pos, quat=_mjcf_quat(optical),
                      size="0.005", rgba="0.1 0.1 0.9 1", group="4")

    # -- the robot ----------------------------------------------------------------------------
    def base(self, world: ET.Element) -> ET.Element:
        """base_link on three planar joints (x, y slides and yaw), one body each.

        One joint per body keeps pinocchio from merging them into a composite joint, so every
        MuJoCo joint name is a pinocchio joint name. The two slide bodies carry a little of
        the base's mass (a moving body needs some).
        """
        spec = self.spec["base"]
        slide_mass = 0.5
        parent = world
        for joint, axis in (("base_x", "1 0 0"), ("base_y", "0 1 0")):
            parent = ET.SubElement(parent, "body", name=f"{joint}_link")
            ET.SubElement(parent, "inertial", pos="0 0 0", mass=_fmt(slide_mass),
                          diaginertia="0.01 0.01 0.01")
            ET.SubElement(parent, "joint", name=joint, type="slide", axis=axis)
        base = ET.SubElement(parent, "body", name=BASE_FRAME)
        size = 2 * np.asarray(spec["chassis"]["size"], float)
        mass = spec["mass"] - 2 * slide_mass
        inertia = mass / 12.0 * np.array([size[1] ** 2 + size[2] ** 2,
                                          size[0] ** 2 + size[2] ** 2,
                                          size[0] ** 2 + size[1] ** 2])
        ET.SubElement(base, "inertial", pos=_fmt(spec["chassis"]["pos"]), mass=_fmt(mass),
                      diaginertia=_fmt(inertia))
        ET.SubElement(base, "joint", name="base_yaw", type="hinge", axis="0 0 1")
        ET.SubElement(base, "geom", name="base_chassis", type="box",
                      size=_fmt(spec["chassis"]["size"]), pos=_fmt(spec["chassis"]["pos"]),
                      rgba="0.25 0.27 0.3 1", group="1", **ROBOT)
        r = spec["wheel_radius"]
        for k, (x, y) in enumerate(spec["wheels"]):
            ET.SubElement(base, "geom", name=f"base_wheel_{k}", type="cylinder",
                          size=_fmt([r, 0.03]), pos=_fmt([x, y, r]), quat="0.707107 0.707107 0 0",
                          rgba="0.08 0.08 0.08 1", group="1", **VISUAL)
        for joint, gain, limit in (("base_x", spec["linear_gain"], spec["max_linear_velocity"]),
                                   ("base_y", spec["linear_gain"], spec["max_linear_velocity"]),
                                   ("base_yaw", spec["angular_gain"], spec["max_angular_velocity"])):
            self.actuators.append(ET.Element(
                "velocity", name=joint, joint=joint, kv=_fmt(gain), ctrlrange=_fmt([-limit, limit]),
                ctrllimited="true"))
        return base

    def arm(self, torso: ET.Element, side: str) -> None:
        mirror = side == "left"
        m = _MIRROR if mirror else np.eye(3)
        parent = ET.SubElement(torso, "body", name=f"{side}_shoulder",
                               pos=_fmt(m @ np.asarray(self.spec["shoulder"], float)))
        ET.SubElement(parent, "inertial", pos="0 0 0", mass="0.01", diaginertia="1e-6 1e-6 1e-6")
        for entry in self.spec["arm_chain"]:
            parent = self.link(parent, entry, prefix=f"{side}_", mirror=mirror)
        mount = self.spec["hand_mount"]
        rotation = m @ _frame_from_axes(mount["xaxis"], mount["zaxis"]) @ m
        parts = hand_parts(side)
        hand = parts.body
        hand.set("pos", _fmt(m @ np.asarray(mount["pos"], float)))
        hand.set("quat", _mjcf_quat(rotation))
        roll = self.spec["wrist_roll"]
        roll_axis = np.asarray(roll["axis"], float)
        self.joint(hand, roll, f"{side}_", rotation.T @ (-m @ roll_axis if mirror else roll_axis))
        # The wrist camera is fixed to the wrist; its mount is given in the (right) hand frame,
        # and the left hand frame is the mirrored one, hence mirror=mirror here too.
        self.camera(hand, f"{side}_wrist_camera", self.spec["cameras"]["wrist_camera"], mirror)
        parent.append(hand)
        self.actuators += parts.actuators
        self.equalities += parts.equalities
        self.sensors += parts.sensors

    def build(self) -> ET.Element:
        root = ET.Element("mujoco", model="star_robot")
        ET.SubElement(root, "compiler", angle="radian", autolimits="true")
        ET.SubElement(root, "option", timestep="0.002", integrator="implicitfast", cone="elliptic",
                      impratio="10")
        width = max(cam.width for cam in CAMERAS.values())
        height = max(cam.height for cam in CAMERAS.values())
        visual = ET.SubElement(root, "visual")
        ET.SubElement(visual, "global", offwidth=str(width), offheight=str(height))
        world = ET.SubElement(root, "worldbody")
        parent = self.base(world)
        for entry in self.spec["torso_chain"]:
            parent = self.link(parent, entry)
        torso = parent
        head = torso
        for entry in self.spec["head_chain"]:
            head = self.link(head, entry)
        self.camera(head, "head_camera", self.spec["cameras"]["head_camera"])
        for side in SIDES:
            self.arm(torso, side)
        for body in root.iter("body"):
            body.set("gravcomp", "1")   # joint servos hold the robot against gravity
        ET.SubElement(root, "actuator").extend(self.actuators)
        ET.SubElement(root, "equality").extend(self.equalities)
        ET.SubElement(root, "sensor").extend(self.sensors)
        self.write_inertias(root)
        return root

    def write_inertias(self, root: ET.Element) -> None:
        """Replace the mass-carrying geoms' implicit inertia by MuJoCo's computed values."""
        model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        for body in root.iter("body"):
            name = body.get("name")
            if name not in self.sized_links:
                continue
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            inertial = ET.Element("inertial", pos=_fmt(model.body_ipos[b]),
                                  quat=_fmt(model.body_iquat[b]), mass=_fmt(model.body_mass[b]),
                                  diaginertia=_fmt(model.body_inertia[b]))
            body.insert(0, inertial)
            for geom in body.findall("geom"):
                geom.attrib.pop("mass", None)


def robot_tree(spec: dict | None = None) -> ET.Element:
    """The robot's MJCF as an element tree (``<mujoco>`` root)."""
    return RobotBuilder(spec or load_robot_spec()).build()


def robot_mjcf() -> str:
    """The generated config/robot/star_robot.xml."""
    root = robot_tree()
    ET.indent(root)
    header = ("<!-- Generated by star-generate-description from config/robot/robot.yaml, "
              "hand.yaml and config/taxels.yaml. Do not edit. -->\n")
    return header + ET.tostring(root, encoding="unicode") + "\n"
