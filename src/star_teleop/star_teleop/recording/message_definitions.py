"""ROS 2 message definitions as rosbag2 stores them in MCAP schemas, found through the ament index.

rosbag2's MCAP storage writes, per message type, a schema named ``pkg/msg/Type`` with
encoding ``ros2msg`` whose data is the type's ``.msg`` text followed by every dependency
(depth first, each once), each introduced by a line of 80 ``=`` and a ``MSG: pkg/Type`` line.
The channel's ``topic_type_hash`` is the type's RIHS01 hash, read from the type description
(``share/<pkg>/msg/<Type>.json``) that rosidl installs next to the ``.msg`` file.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

SCHEMA_ENCODING = "ros2msg"
DEPENDENCY_SEPARATOR = "=" * 80 + "\n"

_TYPE_NAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
# The type token at the start of a field line ("std_msgs/Header" in "std_msgs/Header header").
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                         "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"})


class DefinitionNotFoundError(LookupError):
    """A message type's .msg file is not in the ament index (AMENT_PREFIX_PATH)."""


@dataclass(frozen=True)
class MessageDefinition:
    """What a recorder needs to know about one message type, without deserializing it."""

    type_name: str          # pkg/msg/Type
    text: str               # full concatenated definition (the MCAP schema data)
    type_hash: str          # RIHS01_<sha256 hex>
    has_leading_header: bool  # the first field is std_msgs/Header: CDR bytes 4..12 are its stamp

    @property
    def schema_data(self) -> bytes:
        return self.text.encode("utf-8")


def split_type_name(type_name: str) -> tuple[str, str]:
    """``("sensor_msgs", "Image")`` from ``sensor_msgs/msg/Image`` or ``sensor_msgs/Image``."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f"message type must look like pkg/msg/Type, got {type_name!r}")
    return match.group(1), match.group(2)


def _msg_dir(package: str) -> Path:
    try:
        return Path(get_package_share_directory(package)) / "msg"
    except (PackageNotFoundError, ValueError):
        raise DefinitionNotFoundError(
            f"package {package!r} is not in the ament index; is AMENT_PREFIX_PATH set "
            f"(source scripts/env.sh or a ROS setup.bash)?") from None


@lru_cache(maxsize=None)
def _msg_text(package: str, name: str) -> str:
    path = _msg_dir(package) / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DefinitionNotFoundError(f"no message definition {path}") from None


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text as ``pkg/Type``, sorted (as rosbag2 orders them)."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


def full_text(type_name: str) -> str:
    """The concatenated definition of ``type_name`` and all its dependencies (rosbag2 format)."""
    seen: set[str] = set()

    def append(package: str, name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"message definition of {type_name} nests too deeply")
        text = _msg_text(package, name)
        out = text
        for dep in _dependencies(text, package):
            dep_package, dep_name = split_type_name(dep)
            key = f"{dep_package}/{dep_name}"
            if key in seen:
                continue
            seen.add(key)
            out += "\n" + DEPENDENCY_SEPARATOR + f"MSG: {key}\n" + append(dep_package, dep_name,
                                                                         depth - 1)
        return out

    package, name = split_type_name(type_name)
    return append(package, name, 50)


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its installed type description (.json)."""
    package, name = split_type_name(type_name)
    path = _msg_dir(package) / f"{name}.json"
    try:
        hashes = json.loads(path.read_text(encoding="utf-8"))["type_hashes"]
    except FileNotFoundError:
        raise DefinitionNotFoundError(f"no type description {path}") from None
    wanted = f"{package}/msg/{name}"
    for entry in hashes:
        if entry["type_name"] == wanted:
            return str(entry["hash_string"])
    raise DefinitionNotFoundError(f"{path} has no hash for {wanted}")


def _first_field_type(text: str) -> str | None:
    for line in text.splitlines():
        body = line.split("#", 1)[0].strip()
        if body:
            return body.split()[0]
    return None


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> MessageDefinition:
    """Definition text, type hash and header layout of a message type (cached)."""
    package, name = split_type_name(type_name)
    first = _first_field_type(_msg_text(package, name))
    leading_header = first == "std_msgs/Header" or (package == "std_msgs" and first == "Header")
    return MessageDefinition(type_name=f"{package}/msg/{name}", text=full_text(type_name),
                             type_hash=type_hash(type_name), has_leading_header=leading_header)
