"""64-dim state/action layout and the relative-to-current-state transform."""
import numpy as np
import pytest

from star_msgs_py import rotations
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.vectors import (ACTIVE_DIM, EE_SLICES, HAND_SLICES, RobotVector, dim_names, pack,
                                  to_absolute, to_relative, unpack)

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


def test_relative_of_current_state_is_identity_and_hand_targets_stay_absolute():
    s = random_vector()
    rel = to_relative(s, s)
    for side in ("left", "right"):
        ee = EE_SLICES[side]
        np.testing.assert_allclose(rel[ee], [0, 0, 0, 0, 0, 0, 1], atol=1e-6)
        np.testing.assert_allclose(rel[HAND_SLICES[side]], s[HAND_SLICES[side]], atol=1e-6)
    target = random_vector()             # where a hand is sent does not depend on where it is
    np.testing.assert_array_equal(to_relative(target, s)[HAND_SLICES["left"]],
                                  to_relative(target, random_vector())[HAND_SLICES["left"]])


def test_relative_round_trip_over_a_chunk():
    s = random_vector()
    chunk = random_vector((50,))
    rel = to_relative(chunk, s)
    assert rel.shape == (50, 64) and not rel[:, 34:].any()
    back = to_absolute(rel, s)
    for side in ("left", "right"):
        ee = EE_SLICES[side]
        np.testing.assert_allclose(back[:, ee][:, :3], chunk[:, ee][:, :3], atol=1e-6)
        q_back, q_chunk = back[:, ee][:, 3:], chunk[:, ee][:, 3:]
        sign = np.sign(np.sum(q_back * q_chunk, axis=-1, keepdims=True))  # q and -q are equal
        np.testing.assert_allclose(q_back * sign, q_chunk, atol=1e-6)
        np.testing.assert_allclose(back[:, HAND_SLICES[side]], chunk[:, HAND_SLICES[side]],
                                   atol=1e-6)


def test_relative_rotation_is_in_the_current_ee_frame():
    s = random_vector()
    q_s = s[EE_SLICES["left"]][3:]
    # A target rotated by 90 deg about the current EE's own z axis.
    q_z = np.array([0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    target = s.copy()
    target[3:7] = rotations.multiply(q_s, q_z)
    rel = to_relative(target, s)
    np.testing.assert_allclose(rel[3:7], q_z, atol=1e-6)


def test_relative_rejects_nan_and_bad_state():
    s = random_vector()
    bad = s.copy()
    bad[20] = np.inf
    with pytest.raises(NonFiniteError):
        to_relative(bad, s)
    with pytest.raises(ShapeError, match=r"\(64,\)"):
        to_relative(s, random_vector((2,)))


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
