"""64-dim state/action layout and the targets the model predicts in it."""
import numpy as np
import pytest

from star_msgs_py import rotations
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.vectors import (ACTIVE_DIM, EE_SLICES, HAND_SLICES, RobotVector, as_targets,
                                  dim_names, pack, unpack)

RNG = np.random.default_rng(2)


def random_vector(batch=()):
    v = np.zeros((*batch, 64), dtype=np.float32)
    for side in ("left", "right"):
        ee = EE_SLICES[side]
        v[..., ee.start:ee.start + 3] = RNG.uniform(-0.5, 0.5, (*batch, 3))
        v[..., ee.start + 3:ee.stop] = rotations.canonical(
            rotations.normalize(RNG.normal(size=(*batch, 4))))
        v[..., HAND_SLICES[side]] = RNG.uniform(-1, 1.5, (*batch, 10))
    return v


def test_layout_has_34_active_dims_and_names():
    assert ACTIVE_DIM == 34
    names = dim_names()
    assert len(names) == 64 and names[0] == "left_ee_x" and names[13] == "right_ee_qw"
    assert names[14] == "left_thumb_cmc_roll" and names[33] == "right_little_mcp"
    assert names[34] == "pad_34"


def test_pack_unpack_round_trip():
    parts = RobotVector(np.array([0.1, 0.2, 0.3, 0, 0, 0, 2.0]), np.array([1, 2, 3, 0, 0, -1, -1.0]),
                        np.arange(10.0), -np.arange(10.0))
    v = pack(parts)
    assert v.shape == (64,) and v.dtype == np.float32 and not v[34:].any()
    back = unpack(v)
    np.testing.assert_allclose(back.left_ee, [0.1, 0.2, 0.3, 0, 0, 0, 1.0], rtol=1e-6)
    np.testing.assert_allclose(back.right_ee[3:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], rtol=1e-6)  # w >= 0
    np.testing.assert_array_equal(back.left_hand, np.arange(10.0))


def test_pack_and_unpack_reject_bad_input():
    good = dict(left_ee=np.array([0, 0, 0, 0, 0, 0, 1.0]), right_ee=np.array([0, 0, 0, 0, 0, 0, 1.0]),
                left_hand=np.zeros(10), right_hand=np.zeros(10))
    with pytest.raises(ShapeError, match=r"left_hand must have shape \(10,\)"):
        pack(RobotVector(**{**good, "left_hand": np.zeros(9)}))
    with pytest.raises(NonFiniteError, match="right_ee"):
        pack(RobotVector(**{**good, "right_ee": np.array([np.nan, 0, 0, 0, 0, 0, 1.0])}))
    with pytest.raises(ShapeError, match="zero norm"):
        pack(RobotVector(**{**good, "left_ee": np.zeros(7)}))
    v = pack(RobotVector(**good))
    v[40] = 1.0
    with pytest.raises(ShapeError, match="padding"):
        unpack(v)
    with pytest.raises(ShapeError, match="dimension 64"):
        unpack(np.zeros(63))


def test_targets_are_the_vectors_with_unit_quaternions_w_positive():
    chunk = random_vector((50,))
    raw = chunk.copy()
    raw[:, 3:7] *= -2.5                    # a model's raw output: any length, either sign
    targets = as_targets(raw)
    assert targets.shape == (50, 64) and targets.dtype == np.float32 and not targets[:, 34:].any()
    np.testing.assert_allclose(targets, chunk, atol=1e-6)
    assert (targets[:, [6, 13]] >= 0).all()


def test_targets_reject_nan_padding_and_zero_quaternions():
    bad = random_vector()
    bad[20] = np.inf
    with pytest.raises(NonFiniteError):
        as_targets(bad)
    bad = random_vector()
    bad[40] = 1.0
    with pytest.raises(ShapeError, match="padding"):
        as_targets(bad)
    bad = random_vector()
    bad[EE_SLICES["right"]][3:] = 0.0
    with pytest.raises(ShapeError, match="right EE quaternion"):
        as_targets(bad)


def test_matrix_angle_is_the_quaternion_angle():
    a = rotations.normalize(RNG.normal(size=(6, 4)))
    b = rotations.normalize(RNG.normal(size=(6, 4)))
    np.testing.assert_allclose(rotations.matrix_angle(rotations.to_matrix(a), rotations.to_matrix(b)),
                               rotations.angle_between(a, b), atol=1e-7)
    assert rotations.matrix_angle(np.eye(3), np.eye(3)) == 0.0


def test_rotation_vector_gives_its_axis_and_angle():
    vectors = np.array([[0.0, 0.0, np.pi / 2], [0.3, -0.2, 0.1], [0.0, 0.0, 0.0], [1e-10, 0, 0]])
    q = rotations.from_rotation_vector(vectors)
    np.testing.assert_allclose(q[0], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(rotations.angle_between(q, [0, 0, 0, 1.0]),
                               np.linalg.norm(vectors, axis=1), atol=1e-9)
    np.testing.assert_allclose(q[2], [0, 0, 0, 1.0])
