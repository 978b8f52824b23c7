"""sensor_msgs/JointState <-> named vectors, matched by joint name (order-independent)."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import JointState

from .errors import MissingNameError, ShapeError, require_finite
from .stamps import ns_to_stamp

FIELDS = ("position", "velocity", "effort")


def encode_joint_state(names: Sequence[str], positions: np.ndarray,
                       velocities: np.ndarray | None = None, efforts: np.ndarray | None = None,
                       *, stamp_ns: int = 0, frame_id: str = "") -> JointState:
    """A JointState with the given names and per-name values; NaN or a length mismatch raises."""
    names = [str(n) for n in names]
    if len(set(names)) != len(names):
        raise ShapeError(f"duplicate joint names: {sorted({n for n in names if names.count(n) > 1})}")
    msg = JointState(name=names)
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    for field, values in zip(FIELDS, (positions, velocities, efforts)):
        if values is None:
            continue
        array = np.asarray(values, dtype=np.float64).reshape(-1)
        if array.size != len(names):
            raise ShapeError(f"{field} has {array.size} values for {len(names)} joint names")
        require_finite(array, f"joint {field}")
        setattr(msg, field, array.tolist())
    return msg


def decode_joint_state(msg: JointState, names: Sequence[str], field: str = "position") -> np.ndarray:
    """Values of ``field`` for ``names``, in that order (float64).

    Raises :class:`MissingNameError` listing every requested name the message lacks, and
    rejects duplicate names, length mismatches and NaN/inf in any numeric field.
    """
    index = joint_index(msg)
    missing = [n for n in names if n not in index]
    if missing:
        raise MissingNameError(f"JointState lacks joints {missing} (has {len(index)} names)")
    values = _field_array(msg, field)
    if values.size == 0:
        raise ShapeError(f"JointState has no {field} values")
    return values[[index[n] for n in names]]


def decode_named_positions(msg: JointState) -> tuple[list[str], np.ndarray]:
    """All ``(names, positions)`` of a JointState that may name any subset of joints (e.g. a
    partial joint command); no names, a position missing for a name, duplicates or NaN raise."""
    index = joint_index(msg)
    if not index or len(msg.position) != len(index):
        raise ShapeError(f"needs one position per name, got {len(index)} names "
                         f"and {len(msg.position)} positions")
    return list(msg.name), np.asarray(msg.position, dtype=np.float64)


def joint_index(msg: JointState) -> dict[str, int]:
    """Name -> index of a JointState after checking its arrays are consistent and finite."""
    names = list(msg.name)
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        raise ShapeError(f"JointState repeats joint names: "
                         f"{sorted({n for n in names if names.count(n) > 1})}")
    for field in FIELDS:
        _field_array(msg, field, expected=len(names))
    return index


def _field_array(msg: JointState, field: str, expected: int | None = None) -> np.ndarray:
    if field not in FIELDS:
        raise ValueError(f"field must be one of {FIELDS}, got {field!r}")
    values = np.asarray(getattr(msg, field), dtype=np.float64)
    if expected is not None and values.size not in (0, expected):
        raise ShapeError(f"JointState {field} has {values.size} values for {expected} names")
    require_finite(values, f"JointState {field}")
    return values
