"""Tactile sensor_msgs/PointCloud2 <-> (268,) forces and (268, 3) taxel positions.

One point per taxel in canonical taxel order (config/taxels.yaml); fields x, y, z (taxel
position in the hand base frame, metres) and force (normal force, newtons), all float32.
Decoding reads any point_step and field offsets a producer chose, via a numpy structured view.
"""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from .contract import TAXELS_PER_HAND
from .errors import FieldError, ShapeError, require_finite
from .stamps import ns_to_stamp

FIELD_NAMES = ("x", "y", "z", "force")
_POINT_STEP = 16
_ENCODE_DTYPE = np.dtype([(name, "<f4") for name in FIELD_NAMES])


def encode_tactile(forces: np.ndarray, positions: np.ndarray, *, stamp_ns: int = 0,
                   frame_id: str = "") -> PointCloud2:
    """A PointCloud2 of one hand's taxels; NaN/inf or a wrong shape raises."""
    f = np.asarray(forces, dtype=np.float32)
    p = np.asarray(positions, dtype=np.float32)
    if f.shape != (TAXELS_PER_HAND,):
        raise ShapeError(f"tactile forces must have shape ({TAXELS_PER_HAND},), got {f.shape}")
    if p.shape != (TAXELS_PER_HAND, 3):
        raise ShapeError(f"taxel positions must have shape ({TAXELS_PER_HAND}, 3), got {p.shape}")
    require_finite(f, "tactile forces")
    require_finite(p, "taxel positions")
    points = np.empty(TAXELS_PER_HAND, dtype=_ENCODE_DTYPE)
    points["x"], points["y"], points["z"] = p[:, 0], p[:, 1], p[:, 2]
    points["force"] = f
    msg = PointCloud2(height=1, width=TAXELS_PER_HAND, is_bigendian=False,
                      point_step=_POINT_STEP, row_step=_POINT_STEP * TAXELS_PER_HAND,
                      is_dense=True)
    msg.fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, name in enumerate(FIELD_NAMES)]
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.data = points.tobytes()
    return msg


def decode_tactile(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """``(forces (268,), positions (268, 3))`` as float32 copies; any layout error raises."""
    count = int(msg.height) * int(msg.width)
    if count != TAXELS_PER_HAND:
        raise ShapeError(f"tactile cloud has {msg.width}x{msg.height} = {count} points, "
                         f"expected {TAXELS_PER_HAND}")
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if row_step != point_step * int(msg.width):
        raise ShapeError(f"tactile cloud row_step {row_step} != point_step*width "
                         f"= {point_step * int(msg.width)}")
    fields = {f.name: f for f in msg.fields}
    missing = [name for name in FIELD_NAMES if name not in fields]
    if missing:
        raise FieldError(f"tactile cloud lacks fields {missing}; has {sorted(fields)}")
    byte_order = ">" if msg.is_bigendian else "<"
    for name in FIELD_NAMES:
        field = fields[name]
        if field.datatype != PointField.FLOAT32 or field.count != 1:
            raise FieldError(f"tactile field {name!r} must be one FLOAT32 (datatype 7), got "
                             f"datatype {field.datatype} count {field.count}")
        if field.offset + 4 > point_step:
            raise FieldError(f"tactile field {name!r} at offset {field.offset} does not fit "
                             f"point_step {point_step}")
    dtype = np.dtype({"names": list(FIELD_NAMES),
                      "formats": [byte_order + "f4"] * len(FIELD_NAMES),
                      "offsets": [fields[name].offset for name in FIELD_NAMES],
                      "itemsize": point_step})
    buffer = np.frombuffer(msg.data, dtype=np.uint8)
    if buffer.size != row_step * int(msg.height):
        raise ShapeError(f"tactile cloud data has {buffer.size} bytes, expected "
                         f"{row_step * int(msg.height)}")
    points = buffer.view(dtype)
    forces = points["force"].astype(np.float32)
    positions = np.stack([points["x"], points["y"], points["z"]], axis=-1).astype(np.float32)
    require_finite(forces, "tactile forces")
    require_finite(positions, "taxel positions")
    return forces, positions
