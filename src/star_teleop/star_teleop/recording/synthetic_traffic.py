"""Synthetic contract traffic whose content is a known function of its stamp.

For the demo, the recorder benchmark and the tests: ``SyntheticRobot.message(key, t_ns)``
builds the contract message of stream ``key`` stamped ``t_ns``, and ``expected(key, t_ns)``
returns the values it carries, so a reader can check every decoded sample (and which sample
a 30 Hz frame used) exactly. Images are a fixed random texture whose first pixel row encodes
the stamp; nothing here is meant to look like a robot.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from geometry_msgs.msg import Twist
from sensor_msgs.msg import Joy
from std_msgs.msg import String

from star_msgs_py.contract import (BASE_FRAME, CAMERAS, SIDES, TAXELS_PER_HAND, TOPICS, hand_frame,
                                   hand_joint_names)
from star_msgs_py.episode_codec import EpisodeStatus, encode_episode_status
from star_msgs_py.image_codec import camera_info, encode_image
from star_msgs_py.joint_codec import encode_joint_state
from star_msgs_py.pose_codec import encode_pose
from star_msgs_py.stamps import ns_to_stamp
from star_msgs_py.tactile_codec import encode_tactile

NS = 1_000_000_000
INSTRUCTION = "pick up the earbud and flip it over"


def seconds(t_ns: int) -> float:
    """The stamp as seconds modulo 1000, so float32 arrays keep it to ~0.1 ms."""
    return (int(t_ns) % (1000 * NS)) / NS


def stream_rate_hz(key: str) -> float:
    """Publishing rate of a stream: the contract's nominal rate (30 Hz where it says 'any')."""
    return TOPICS[key].rate_hz or 30.0


class SyntheticRobot:
    """Deterministic messages for every contract stream the recorder and exporter use."""

    def __init__(self, *, seed: int = 0, image_scale: float = 1.0) -> None:
        rng = np.random.default_rng(seed)
        self.image_shapes = {name: (max(8, int(cam.height * image_scale)),
                                    max(8, int(cam.width * image_scale)))
                             for name, cam in CAMERAS.items()}
        self._textures = {name: rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
                          for name, shape in self.image_shapes.items()}
        self._taxel_positions = rng.normal(scale=0.02, size=(TAXELS_PER_HAND, 3)).astype(np.float32)
        self._all_joints = [n for side in SIDES for n in hand_joint_names(side)] + \
            [f"{side}_arm_joint_{i}" for side in SIDES for i in range(1, 8)]

    # -- ground truth -------------------------------------------------------------------------
    @staticmethod
    def pose(key: str, t_ns: int) -> np.ndarray:
        """xyz = (0.45 + 0.01 (t mod 10), offset, 0.5) with t in seconds (within an arm's reach
        whatever the hour, and a different x every sample); a slowly turning unit quaternion."""
        t = seconds(t_ns)
        offset = {"left_arm/ee_pose": 0.1, "right_arm/ee_pose": 0.2,
                  "left_arm/ee_command": 0.3, "right_arm/ee_command": 0.4}[key]
        half = 0.05 * t
        return np.array([0.45 + 0.01 * (t % 10.0), offset, 0.5, 0.0, 0.0, np.sin(half),
                         np.cos(half)])

    @staticmethod
    def hand(side: str, t_ns: int, *, commanded: bool) -> np.ndarray:
        t = seconds(t_ns) % 10.0           # joints stay within a hand's ranges whatever the hour
        return 0.1 * np.arange(1, 11) + 0.01 * t + (0.5 if commanded else 0.0) + \
            (0.0 if side == "left" else 1.0)

    @staticmethod
    def forces(side: str, t_ns: int) -> np.ndarray:
        t = seconds(t_ns)
        k = np.arange(TAXELS_PER_HAND)
        return (np.abs(np.sin(0.05 * k + t + (0.0 if side == "left" else 1.0))) * 2.0
                ).astype(np.float32)

    def image(self, camera: str, t_ns: int) -> np.ndarray:
        pixels = self._textures[camera].copy()
        pixels[0, :8, 0] = np.frombuffer(int(t_ns).to_bytes(8, "little"), dtype=np.uint8)
        return pixels

    # -- messages -----------------------------------------------------------------------------
    def message(self, key: str, t_ns: int):
        """The contract message of stream ``key`` at ``t_ns``."""
        spec = TOPICS[key]
        if spec.msg_type == "sensor_msgs/msg/Image":
            camera = key.split("/")[0]
            return encode_image(self.image(camera, t_ns), stamp_ns=t_ns,
                                frame_id=CAMERAS[camera].frame_id)
        if spec.msg_type == "sensor_msgs/msg/CameraInfo":
            height, width = self.image_shapes[key.split("/")[0]]
            return camera_info(width, height, 500.0, 500.0, width / 2, height / 2, stamp_ns=t_ns)
        if key.endswith("_hand/tactile"):
            side = key.split("_")[0]
            return encode_tactile(self.forces(side, t_ns), self._taxel_positions, stamp_ns=t_ns,
                                  frame_id=hand_frame(side))
        if key == "joint_states":
            positions = np.concatenate([self.hand(s, t_ns, commanded=False) for s in SIDES]
                                       + [np.full(14, seconds(t_ns))])
            return encode_joint_state(self._all_joints, positions, np.zeros(len(positions)),
                                      stamp_ns=t_ns)
        if key.endswith("_hand/joint_command"):
            side = key.split("_")[0]
            return encode_joint_state(hand_joint_names(side),
                                      self.hand(side, t_ns, commanded=True), stamp_ns=t_ns)
        if key.startswith("glove/"):
            side = key.split("/")[1]
            names = [f"{side}_glove_encoder_{i}" for i in range(20)]
            return encode_joint_state(names, np.full(20, seconds(t_ns)), stamp_ns=t_ns)
        if spec.msg_type == "sensor_msgs/msg/Joy":
            msg = Joy(axes=[0.0, 0.0], buttons=[0, 0, 0])
            msg.header.stamp = ns_to_stamp(t_ns)
            return msg
        if spec.msg_type == "geometry_msgs/msg/PoseStamped":
            return encode_pose(self.pose(key, t_ns) if key in _POSE_KEYS else
                               np.array([0, 0, 0, 0, 0, 0, 1.0]), stamp_ns=t_ns,
                               frame_id=BASE_FRAME)
        if spec.msg_type == "std_msgs/msg/String":
            return String(data=INSTRUCTION)
        if spec.msg_type == "geometry_msgs/msg/Twist":
            return Twist()
        if key == "episode/status":          # one episode (seed 0) that started at t = 0
            return encode_episode_status(EpisodeStatus(
                "earbud_flipping", 0, ("grasp", "rotate", "release"), (False,) * 3, False,
                episode_start_ns=0, stamp_ns=t_ns))
        raise KeyError(f"no synthetic message for {key!r} ({spec.msg_type})")


_POSE_KEYS = ("left_arm/ee_pose", "right_arm/ee_pose", "left_arm/ee_command",
              "right_arm/ee_command")


class ContractTrafficPublisher:
    """Publishes ``robot``'s messages of ``keys`` on ``node`` at each stream's contract rate,
    stamped with the wall clock, counting what it sent (the instruction once: it is latched)."""

    def __init__(self, node, keys, robot: SyntheticRobot) -> None:
        from star_msgs_py.contract import message_class
        from star_msgs_py.qos import qos_for

        now = time.time_ns()
        self.streams = []
        for key in keys:
            spec = TOPICS[key]
            pub = node.create_publisher(message_class(spec.msg_type), spec.name, qos_for(spec))
            self.streams.append((key, pub, robot.message(key, now), 1.0 / stream_rate_hz(key)))
        self.sent = {key: 0 for key in keys}
        self.camera_bytes = 0

    def wait_for_subscribers(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while any(pub.get_subscription_count() < 1 for _, pub, _, _ in self.streams):
            if time.monotonic() > deadline:
                raise TimeoutError("no subscriber on some stream within the timeout")
            time.sleep(0.05)

    def run(self, duration_s: float = float("inf"), stop: threading.Event | None = None) -> None:
        """Publish for ``duration_s`` seconds, or until ``stop`` is set."""
        start = time.monotonic()
        due = [start] * len(self.streams)
        stop = stop or threading.Event()
        while not stop.is_set():
            k = min(range(len(due)), key=due.__getitem__)
            if due[k] - start >= duration_s:
                return
            wait = due[k] - time.monotonic()
            if wait > 0 and stop.wait(wait):
                return
            key, pub, msg, period = self.streams[k]
            if hasattr(msg, "header"):
                msg.header.stamp = ns_to_stamp(time.time_ns())
            pub.publish(msg)
            self.sent[key] += 1
            if key.endswith("/image"):
                self.camera_bytes += len(msg.data)
            due[k] = float("inf") if TOPICS[key].qos == "latched" else due[k] + period
