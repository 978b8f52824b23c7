"""The rosbag2 conventions of an MCAP file (Jazzy, bag metadata version 9), as plain data.

* Header profile ``ros2``; message encoding ``cdr``; schemas from ``message_definitions``.
* Channel metadata: ``offered_qos_profiles`` (YAML list of the publishers' QoS, policies as
  rmw short names) and ``topic_type_hash`` (RIHS01).
* A metadata record named ``rosbag2`` whose ``serialized_metadata`` is the bag's
  ``BagMetadata`` YAML; the same document under ``rosbag2_bagfile_information`` is the bag
  directory's ``metadata.yaml``.
* Log time = receive time, publish time = the message's source stamp.
"""
from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import yaml

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
STORAGE_IDENTIFIER = "mcap"
METADATA_VERSION = 9
ROSBAG2_METADATA_NAME = "rosbag2"
ROS_DISTRO = "jazzy"
INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE


def duration_yaml(nanoseconds: int) -> dict[str, int]:
    """An rmw_time_t as rosbag2 writes it: ``{sec, nsec}``."""
    ns = int(nanoseconds)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile_yaml(history: str, depth: int, reliability: str, durability: str, *,
                     deadline_ns: int = INFINITE_NS, lifespan_ns: int = INFINITE_NS,
                     liveliness: str = "automatic",
                     liveliness_lease_duration_ns: int = INFINITE_NS,
                     avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile in rosbag2's version-9 form (policies as rmw short names)."""
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": duration_yaml(deadline_ns),
            "lifespan": duration_yaml(lifespan_ns), "liveliness": liveliness,
            "liveliness_lease_duration": duration_yaml(liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions)}


def dump_yaml(document) -> str:
    """YAML in block style with keys in insertion order (as yaml-cpp's emitter writes them)."""
    return yaml.safe_dump(document, sort_keys=False, default_flow_style=False,
                          allow_unicode=True).rstrip("\n")


def offered_qos_profiles_yaml(profiles: Sequence[Mapping]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string ("" when no publisher was seen)."""
    return dump_yaml([dict(p) for p in profiles]) if profiles else ""


def channel_metadata(profiles: Sequence[Mapping], type_hash: str) -> dict[str, str]:
    """The metadata map rosbag2 puts on every MCAP channel."""
    return {"offered_qos_profiles": offered_qos_profiles_yaml(profiles),
            "topic_type_hash": type_hash}


@dataclass
class TopicSummary:
    """One topic of a bag as ``BagMetadata.topics_with_message_count`` lists it."""

    name: str
    type_name: str
    type_hash: str
    offered_qos_profiles: list[dict] = field(default_factory=list)
    message_count: int = 0


def bag_metadata(*, file_name: str, topics: Sequence[TopicSummary], start_ns: int | None,
                 end_ns: int | None) -> dict:
    """rosbag2's BagMetadata (version 9) for a one-file bag, as a YAML-ready dict.

    ``start_ns``/``end_ns`` are the first and last log times (None when the bag is empty).
    MCAP chunk compression is internal to the file, so rosbag2's own ``compression_format``
    (whole-file or per-message compression) stays empty, as rosbag2 writes it.
    """
    count = sum(t.message_count for t in topics)
    starting = INFINITE_NS if start_ns is None else int(start_ns)
    duration = 0 if start_ns is None or end_ns is None else int(end_ns) - int(start_ns)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": starting},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name,
                                "serialization_format": MESSAGE_ENCODING,
                                "offered_qos_profiles": [dict(p) for p in t.offered_qos_profiles],
                                "type_description_hash": t.type_hash},
             "message_count": int(t.message_count)} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": starting},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }


def rosbag2_metadata_record(metadata: dict) -> dict[str, str]:
    """The key/value map of the MCAP metadata record named ``rosbag2``."""
    return {"serialized_metadata": dump_yaml(metadata)}


def metadata_yaml_file(metadata: dict) -> str:
    """The bag directory's ``metadata.yaml`` text."""
    return dump_yaml({"rosbag2_bagfile_information": metadata}) + "\n"


_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}


def cdr_header_stamp_ns(data: bytes) -> int | None:
    """The ``header.stamp`` of a CDR-serialized message whose first field is a std_msgs/Header.

    CDR starts with a 4-byte encapsulation header (byte 1: 0 big-, 1 little-endian); the stamp
    (int32 sec, uint32 nanosec) follows at offset 4. Returns None for data too short or with an
    unknown encapsulation, so a malformed message never raises on the hot path.
    """
    if len(data) < 12:
        return None
    layout = _STAMP.get(data[1])
    if layout is None:
        return None
    sec, nanosec = layout.unpack_from(data, 4)
    if sec < 0 or nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec
