"""JointState by-name codec and PoseStamped / Twist codecs."""
import numpy as np
import pytest
from sensor_msgs.msg import JointState

from star_msgs_py.contract import hand_joint_names
from star_msgs_py.errors import ContractError, MissingNameError, NonFiniteError, ShapeError
from star_msgs_py.joint_codec import decode_joint_state, decode_named_positions, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, decode_twist, encode_pose, encode_twist


def test_joint_state_round_trip_by_name_in_any_order():
    names = hand_joint_names("left")
    positions = np.linspace(-1, 1, 10)
    velocities = np.arange(10.0)
    msg = encode_joint_state(names, positions, velocities, stamp_ns=7)
    np.testing.assert_array_equal(decode_joint_state(msg, names), positions)
    wanted = names[::-1][:4]
    np.testing.assert_array_equal(decode_joint_state(msg, wanted), positions[::-1][:4])
    np.testing.assert_array_equal(decode_joint_state(msg, wanted, "velocity"),
                                  velocities[::-1][:4])


def test_missing_names_are_all_listed():
    msg = encode_joint_state(["a", "b"], [1.0, 2.0])
    with pytest.raises(MissingNameError, match=r"\['c', 'd'\]"):
        decode_joint_state(msg, ["a", "c", "d"])


def test_inconsistent_joint_states_raise():
    with pytest.raises(ShapeError, match="3 values for 2"):
        decode_joint_state(JointState(name=["a", "b"], position=[1.0, 2.0, 3.0]), ["a"])
    with pytest.raises(ShapeError, match="repeats"):
        decode_joint_state(JointState(name=["a", "a"], position=[1.0, 2.0]), ["a"])
    with pytest.raises(ShapeError, match="no velocity"):
        decode_joint_state(JointState(name=["a"], position=[1.0]), ["a"], "velocity")
    with pytest.raises(ShapeError, match="duplicate"):
        encode_joint_state(["a", "a"], [1.0, 2.0])
    with pytest.raises(ShapeError, match="2 values for 3"):
        encode_joint_state(["a", "b", "c"], [1.0, 2.0])


@pytest.mark.parametrize("field", ["position", "velocity", "effort"])
def test_non_finite_joint_values_raise_in_any_field(field):
    msg = JointState(name=["a", "b"], position=[0.0, 0.0])
    setattr(msg, field, [0.0, float("nan")])
    with pytest.raises(NonFiniteError, match=field):
        decode_joint_state(msg, ["a"])
    with pytest.raises(NonFiniteError):
        encode_joint_state(["a"], [float("inf")])


def test_pose_round_trip_normalizes():
    pose = np.array([0.1, -0.2, 0.3, 0.0, 0.0, 2.0, 2.0])
    msg = encode_pose(pose, frame_id="base_link")
    out = decode_pose(msg)
    np.testing.assert_allclose(out[:3], pose[:3])
    np.testing.assert_allclose(out[3:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    assert msg.header.frame_id == "base_link"


@pytest.mark.parametrize("pose,error,match", [
    ([0, 0, np.nan, 0, 0, 0, 1], NonFiniteError, "NaN"),
    ([0, 0, 0, 0, 0, 0, 0], ShapeError, "zero norm"),
    ([0, 0, 0, 0, 0, 1], ShapeError, r"\(7,\)"),
])
def test_bad_poses_raise(pose, error, match):
    with pytest.raises(error, match=match):
        encode_pose(np.array(pose, dtype=float))


def test_decode_pose_rejects_nan_and_zero_quaternion():
    msg = encode_pose(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    msg.pose.position.y = float("inf")
    with pytest.raises(NonFiniteError):
        decode_pose(msg)
    msg = encode_pose(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    msg.pose.orientation.w = 0.0
    with pytest.raises(ShapeError, match="zero norm"):
        decode_pose(msg)


def test_twist_round_trip_and_nan():
    v = np.array([0.1, 0, 0, 0, 0, -0.5])
    np.testing.assert_array_equal(decode_twist(encode_twist(v)), v)
    msg = encode_twist(v)
    msg.angular.z = float("nan")
    with pytest.raises(NonFiniteError):
        decode_twist(msg)


def test_named_positions_of_a_partial_command():
    names, positions = decode_named_positions(encode_joint_state(["b", "a"], [2.0, 1.0]))
    assert names == ["b", "a"] and positions.tolist() == [2.0, 1.0]
    for bad in (JointState(), JointState(name=["a"], velocity=[0.1]),
                JointState(name=["a"], position=[float("inf")])):
        with pytest.raises(ContractError):
            decode_named_positions(bad)


def test_pose_array_round_trip_normalizes_and_rejects_nan():
    from star_msgs_py.errors import ContractError
    from star_msgs_py.pose_codec import decode_pose_array, encode_pose_array
    poses = np.array([[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 2.0], [1.0, -1.0, 0.5, 1.0, 1.0, 0.0, 0.0]])
    decoded = decode_pose_array(encode_pose_array(poses, stamp_ns=5, frame_id="base_link"))
    np.testing.assert_allclose(decoded[:, :3], poses[:, :3])
    np.testing.assert_allclose(np.linalg.norm(decoded[:, 3:], axis=1), 1.0)
    assert decode_pose_array(encode_pose_array(np.zeros((0, 7)))).shape == (0, 7)
    with pytest.raises(ContractError):
        encode_pose_array(np.full((1, 7), np.nan))
