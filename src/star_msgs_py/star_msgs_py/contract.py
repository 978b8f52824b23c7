"""The topic contract (docs/contract.md) as one table, plus the names every package shares.

Every topic name here is a default: nodes expose each as a parameter so it can be remapped.
This module imports no ROS code; ``message_class`` imports a message type on demand.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Literal

SIDES: tuple[str, str] = ("left", "right")

QosKind = Literal["sensor", "state", "command", "latched", "clock"]


@dataclass(frozen=True)
class TopicSpec:
    """One contract topic: default name, ROS type, QoS class and nominal rate (Hz, None = any)."""

    name: str
    msg_type: str
    qos: QosKind
    rate_hz: float | None
    description: str


@dataclass(frozen=True)
class CameraSpec:
    """A camera of the robot: topic prefix and native resolution (width, height)."""

    name: str
    width: int
    height: int
    rate_hz: float = 30.0

    @property
    def image_topic(self) -> str:
        return f"/{self.name}/image_raw"

    @property
    def info_topic(self) -> str:
        return f"/{self.name}/camera_info"

    @property
    def frame_id(self) -> str:
        return f"{self.name}_optical_frame"


CAMERAS: dict[str, CameraSpec] = {
    "head_camera": CameraSpec("head_camera", 1280, 800),
    "left_wrist_camera": CameraSpec("left_wrist_camera", 640, 528),
    "right_wrist_camera": CameraSpec("right_wrist_camera", 640, 528),
}

TAXELS_PER_HAND = 268
STATE_DIM = 64
ACTION_HORIZON = 50
CONTROL_RATE_HZ = 30.0

# The 10 actuated hand joints, in the order of the state/action vector (paper appendix):
# thumb 3; abduction of index, ring, little; flexion of index, middle, ring, little.
HAND_ACTUATED_JOINTS: tuple[str, ...] = (
    "thumb_cmc_roll",
    "thumb_cmc_yaw",
    "thumb_mcp",
    "index_abduction",
    "ring_abduction",
    "little_abduction",
    "index_mcp",
    "middle_mcp",
    "ring_mcp",
    "little_mcp",
)


def hand_joint_names(side: str) -> list[str]:
    """Names of one hand's 10 actuated joints as they appear on /joint_states and joint_command."""
    check_side(side)
    return [f"{side}_{joint}" for joint in HAND_ACTUATED_JOINTS]


def hand_frame(side: str) -> str:
    """Frame of a hand's base link; tactile taxel positions are expressed in it."""
    check_side(side)
    return f"{side}_hand_base"


BASE_FRAME = "base_link"


def check_side(side: str) -> None:
    """Raise ValueError unless ``side`` is one of :data:`SIDES`."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")


def _build_topics() -> dict[str, TopicSpec]:
    topics: dict[str, TopicSpec] = {}
    for cam in CAMERAS.values():
        topics[f"{cam.name}/image"] = TopicSpec(
            cam.image_topic, "sensor_msgs/msg/Image", "sensor", cam.rate_hz,
            f"{cam.width}x{cam.height} rgb8")
        topics[f"{cam.name}/info"] = TopicSpec(
            cam.info_topic, "sensor_msgs/msg/CameraInfo", "sensor", cam.rate_hz, "intrinsics")
    for side in SIDES:
        topics[f"{side}_hand/tactile"] = TopicSpec(
            f"/{side}_hand/tactile", "sensor_msgs/msg/PointCloud2", "sensor", 30.0,
            "268 taxels in canonical order; fields x, y, z (hand base frame), force (N)")
    topics["joint_states"] = TopicSpec(
        "/joint_states", "sensor_msgs/msg/JointState", "state", 100.0, "every joint, position + velocity")
    for side in SIDES:
        topics[f"{side}_arm/ee_pose"] = TopicSpec(
            f"/{side}_arm/ee_pose", "geometry_msgs/msg/PoseStamped", "state", 30.0,
            "end-effector pose in the base frame")
        topics[f"{side}_arm/ee_command"] = TopicSpec(
            f"/{side}_arm/ee_command", "geometry_msgs/msg/PoseStamped", "command", 30.0,
            "end-effector target in the base frame")
        topics[f"{side}_hand/joint_command"] = TopicSpec(
            f"/{side}_hand/joint_command", "sensor_msgs/msg/JointState", "command", 30.0,
            "10 actuated joints, names + positions")
    topics["cmd_vel"] = TopicSpec("/cmd_vel", "geometry_msgs/msg/Twist", "command", None, "base motion")
    topics["instruction"] = TopicSpec(
        "/star/instruction", "std_msgs/msg/String", "latched", None, "language instruction")
    for side in SIDES:
        topics[f"glove/{side}"] = TopicSpec(
            f"/glove/{side}/joint_states", "sensor_msgs/msg/JointState", "sensor", 60.0,
            "skeleton-glove encoder angles")
        topics[f"tracker/{side}"] = TopicSpec(
            f"/tracker/{side}/pose", "geometry_msgs/msg/PoseStamped", "sensor", 60.0,
            "wrist tracker pose, tracker world frame")
    topics["paddle"] = TopicSpec("/teleop/paddle", "sensor_msgs/msg/Joy", "command", None,
                                 "engage / clutch / episode buttons")
    topics["clock"] = TopicSpec("/clock", "rosgraph_msgs/msg/Clock", "clock", None, "sim time")
    topics["episode/status"] = TopicSpec(
        "/star/episode_status", "diagnostic_msgs/msg/DiagnosticArray", "latched", 10.0,
        "sim episode: task, seed, subtasks done, success (star_msgs_py.episode_codec)")
    topics["sim/objects"] = TopicSpec(
        "/sim/object_poses", "geometry_msgs/msg/PoseArray", "state", 30.0,
        "sim only: ground-truth poses of the task's objects in the base frame, in the order of "
        "the task file (for scripted experts and debugging; a real robot has no such stream)")
    # Lockstep evaluation (star_msgs_py.lockstep_codec): latched, so only the newest matters and
    # a late joiner gets it.
    topics["lockstep/hold"] = TopicSpec(
        "/star/lockstep/hold", "diagnostic_msgs/msg/DiagnosticArray", "latched", None,
        "sim -> policy: the sim stands at this time; the stamps of what it published")
    topics["lockstep/permit"] = TopicSpec(
        "/star/lockstep/permit", "diagnostic_msgs/msg/DiagnosticArray", "latched", None,
        "policy -> sim: step up to this time once these commands arrived")
    return topics


TOPICS: dict[str, TopicSpec] = _build_topics()
"""Contract topics by key (e.g. ``"left_hand/tactile"``, ``"head_camera/image"``)."""


@dataclass(frozen=True)
class ServiceSpec:
    """One contract service: default name, ROS service type and what it does."""

    name: str
    srv_type: str
    description: str


SERVICES: dict[str, ServiceSpec] = {
    "recorder/start": ServiceSpec("/recorder/start_episode", "std_srvs/srv/Trigger",
                                  "start recording a new episode (fails if one is running)"),
    "recorder/stop": ServiceSpec("/recorder/stop_episode", "std_srvs/srv/Trigger",
                                 "stop the episode and close its file (outcome: success)"),
    "recorder/discard": ServiceSpec("/recorder/discard_episode", "std_srvs/srv/Trigger",
                                    "stop the episode and delete its file"),
    "sim/reset": ServiceSpec("/sim/reset", "std_srvs/srv/Trigger",
                             "reset the sim episode to the parameters 'task' and 'seed' of node "
                             "/star_sim (set them first, e.g. ros2 param set /star_sim seed 3)"),
}
"""Contract services by key; the teleop paddle calls the recorder's, evaluation the sim's."""

SIM_NODE_NAME = "star_sim"
"""Node name of the simulator; its parameters ``task`` and ``seed`` choose what ``sim/reset`` loads."""

POLICY_NODE_NAME = "star_policy"
"""Node name of the policy node; its boolean parameter ``enabled`` starts and stops commanding
(false: no commands; true again: it starts afresh from new observations)."""


def service_class(srv_type: str) -> type:
    """Import a ROS service class from ``pkg/srv/Type``."""
    return message_class(srv_type if srv_type.count("/") == 2 else srv_type.replace("/", "/srv/"))


def topic(key: str) -> TopicSpec:
    """The contract entry for ``key``; a KeyError lists the known keys."""
    try:
        return TOPICS[key]
    except KeyError:
        raise KeyError(f"unknown contract topic {key!r}; known: {sorted(TOPICS)}") from None


def message_class(msg_type: str) -> type:
    """Import a ROS message class from ``pkg/msg/Type`` (or ``pkg/Type``)."""
    parts = msg_type.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type must look like pkg/msg/Type, got {msg_type!r}")
    pkg, kind, name = parts
    module = importlib.import_module(f"{pkg}.{kind}")
    try:
        return getattr(module, name)
    except AttributeError:
        raise ValueError(f"{pkg}.{kind} has no type {name!r}") from None
