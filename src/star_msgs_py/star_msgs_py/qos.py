"""QoS profiles of the contract: best-effort sensors, reliable commands, latched instruction."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .contract import QosKind, TopicSpec

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
"""Cameras, tactile, glove, tracker: newest data matters, a lost sample is not resent."""

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""Robot state (/joint_states, ee_pose): reliable like robot_state_publisher expects; a
best-effort subscriber (e.g. a recorder) still matches it."""

COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""Commands to the robot: reliable."""

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The language instruction: late joiners get the last one."""

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT)
"""/clock, as rclpy's TimeSource subscribes to it (use_sim_time)."""

def reliable(profile: QoSProfile) -> QoSProfile:
    """``profile`` made reliable (lockstep: a sample the other side waits for must arrive)."""
    return QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=profile.durability)


_BY_KIND: dict[str, QoSProfile] = {
    "sensor": SENSOR_QOS,
    "state": STATE_QOS,
    "command": COMMAND_QOS,
    "latched": LATCHED_QOS,
    "clock": CLOCK_QOS,
}


def qos_for(spec_or_kind: TopicSpec | QosKind) -> QoSProfile:
    """The QoS profile of a contract topic (or of a QoS kind name)."""
    kind = spec_or_kind.qos if isinstance(spec_or_kind, TopicSpec) else spec_or_kind
    return _BY_KIND[kind]


def subscriber_qos(spec_or_kind: TopicSpec | QosKind) -> QoSProfile:
    """QoS for a subscriber that must match any publisher of the topic.

    Sensor and state topics get a best-effort subscriber (it matches reliable and best-effort
    publishers alike); commands stay reliable, and the latched instruction and the clock keep
    their own profiles.
    """
    kind = spec_or_kind.qos if isinstance(spec_or_kind, TopicSpec) else spec_or_kind
    if kind in ("latched", "clock", "command"):
        return _BY_KIND[kind]
    return SENSOR_QOS if kind == "sensor" else QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
