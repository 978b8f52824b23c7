"""Tactile PointCloud2 codec: exact round trip, foreign layouts, and clear errors."""
import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2, PointField

from star_msgs_py.errors import FieldError, NonFiniteError, ShapeError
from star_msgs_py.tactile_codec import decode_tactile, encode_tactile

RNG = np.random.default_rng(1)


def sample():
    forces = RNG.uniform(0.0, 20.0, 268).astype(np.float32)
    positions = RNG.uniform(-0.1, 0.1, (268, 3)).astype(np.float32)
    return forces, positions


def test_round_trip_is_exact_and_canonical():
    forces, positions = sample()
    msg = encode_tactile(forces, positions, stamp_ns=42, frame_id="left_hand_base")
    assert (msg.height, msg.width, msg.point_step) == (1, 268, 16)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "force"]
    f, p = decode_tactile(msg)
    np.testing.assert_array_equal(f, forces)
    np.testing.assert_array_equal(p, positions)


def test_foreign_layout_with_padding_and_reordered_fields_decodes():
    forces, positions = sample()
    dtype = np.dtype({"names": ["force", "x", "y", "z"], "formats": [">f4"] * 4,
                      "offsets": [0, 8, 12, 16], "itemsize": 24})
    points = np.zeros(268, dtype=dtype)
    points["force"], points["x"], points["y"], points["z"] = forces, *positions.T
    msg = PointCloud2(height=2, width=134, is_bigendian=True, point_step=24, row_step=24 * 134,
                      data=points.tobytes())
    msg.fields = [PointField(name=n, offset=o, datatype=PointField.FLOAT32, count=1)
                  for n, o in zip(["force", "x", "y", "z"], [0, 8, 12, 16])]
    f, p = decode_tactile(msg)
    np.testing.assert_array_equal(f, forces)
    np.testing.assert_array_equal(p, positions)


def _mutated(**changes):
    msg = encode_tactile(*sample())
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


def test_wrong_point_count_raises():
    with pytest.raises(ShapeError, match="expected 268"):
        decode_tactile(_mutated(width=267, row_step=16 * 267))


def test_missing_field_raises_listing_it():
    msg = encode_tactile(*sample())
    msg.fields = [f for f in msg.fields if f.name != "force"]
    with pytest.raises(FieldError, match=r"lacks fields \['force'\]"):
        decode_tactile(msg)


def test_wrong_field_type_raises():
    msg = encode_tactile(*sample())
    msg.fields[3].datatype = PointField.FLOAT64
    with pytest.raises(FieldError, match="FLOAT32"):
        decode_tactile(msg)


def test_field_outside_point_raises():
    msg = encode_tactile(*sample())
    msg.fields[3].offset = 14
    with pytest.raises(FieldError, match="does not fit"):
        decode_tactile(msg)


def test_truncated_data_and_bad_row_step_raise():
    msg = encode_tactile(*sample())
    msg.data = bytes(msg.data)[:-4]
    with pytest.raises(ShapeError, match="bytes"):
        decode_tactile(msg)
    with pytest.raises(ShapeError, match="row_step"):
        decode_tactile(_mutated(row_step=100))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_raise_both_ways(bad):
    forces, positions = sample()
    forces[7] = bad
    with pytest.raises(NonFiniteError, match="tactile forces"):
        encode_tactile(forces, positions)
    good_f, _ = sample()
    positions[3, 1] = bad
    with pytest.raises(NonFiniteError, match="taxel positions"):
        encode_tactile(good_f, positions)
    # A producer that does not check: the decoder still refuses.
    msg = encode_tactile(*sample())
    raw = np.frombuffer(bytes(msg.data), dtype=np.float32).copy()
    raw[4 * 10 + 3] = bad
    msg.data = raw.tobytes()
    with pytest.raises(NonFiniteError):
        decode_tactile(msg)


def test_encode_rejects_wrong_shapes():
    forces, positions = sample()
    with pytest.raises(ShapeError, match=r"\(268,\)"):
        encode_tactile(forces[:10], positions)
    with pytest.raises(ShapeError, match=r"\(268, 3\)"):
        encode_tactile(forces, positions[:, :2])
