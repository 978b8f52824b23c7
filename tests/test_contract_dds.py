"""Every contract topic's message travels through real Fast DDS (contract QoS) and decodes exactly."""
import numpy as np
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy
from std_msgs.msg import String

from star_msgs_py.contract import CAMERAS, TOPICS, hand_joint_names, message_class
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status, encode_episode_status
from star_msgs_py.image_codec import camera_info, decode_image, encode_image, intrinsics
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.lockstep_codec import (Permit, SimHold, decode_hold, decode_permit, encode_hold,
                                         encode_permit)
from star_msgs_py.pose_codec import (decode_pose, decode_pose_array, decode_twist, encode_pose,
                                     encode_pose_array, encode_twist)
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.stamps import ns_to_stamp, stamp_to_ns
from star_msgs_py.tactile_codec import decode_tactile, encode_tactile

RNG = np.random.default_rng(4)


def sample(key):
    """(message, check(received)) for a contract topic key."""
    spec = TOPICS[key]
    if spec.msg_type == "sensor_msgs/msg/Image":
        cam = CAMERAS[key.split("/")[0]]
        pixels = RNG.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
        return encode_image(pixels, stamp_ns=11), lambda m: np.testing.assert_array_equal(
            decode_image(m), pixels)
    if spec.msg_type == "sensor_msgs/msg/CameraInfo":
        cam = CAMERAS[key.split("/")[0]]
        msg = camera_info(cam.width, cam.height, 500.0, 500.0, cam.width / 2, cam.height / 2)
        return msg, lambda m: np.testing.assert_array_equal(intrinsics(m), intrinsics(msg))
    if spec.msg_type == "sensor_msgs/msg/PointCloud2":
        forces = RNG.uniform(0, 5, 268).astype(np.float32)
        positions = RNG.normal(size=(268, 3)).astype(np.float32)

        def check(m):
            f, p = decode_tactile(m)
            np.testing.assert_array_equal(f, forces)
            np.testing.assert_array_equal(p, positions)
        return encode_tactile(forces, positions, stamp_ns=12), check
    if spec.msg_type == "sensor_msgs/msg/JointState":
        names = hand_joint_names("left") + hand_joint_names("right")
        values = RNG.normal(size=len(names))
        shuffled = RNG.permutation(len(names))
        msg = encode_joint_state([names[i] for i in shuffled], values[shuffled],
                                 values[shuffled] * 2)
        return msg, lambda m: (np.testing.assert_array_equal(decode_joint_state(m, names), values),
                               np.testing.assert_array_equal(
                                   decode_joint_state(m, names, "velocity"), values * 2))
    if spec.msg_type == "geometry_msgs/msg/PoseStamped":
        pose = np.concatenate([RNG.normal(size=3), RNG.normal(size=4)])
        msg = encode_pose(pose, stamp_ns=13, frame_id="base_link")
        return msg, lambda m: np.testing.assert_allclose(decode_pose(m), decode_pose(msg))
    if spec.msg_type == "geometry_msgs/msg/PoseArray":
        poses = np.hstack([RNG.normal(size=(3, 3)), RNG.normal(size=(3, 4))])
        msg = encode_pose_array(poses, stamp_ns=14, frame_id="base_link")
        return msg, lambda m: np.testing.assert_allclose(decode_pose_array(m), decode_pose_array(msg))
    if spec.msg_type == "geometry_msgs/msg/Twist":
        v = RNG.normal(size=6)
        return encode_twist(v), lambda m: np.testing.assert_array_equal(decode_twist(m), v)
    if spec.msg_type == "std_msgs/msg/String":
        text = "flip the earbud \u00e9"
        return String(data=text), lambda m: m.data == text or pytest.fail(m.data)
    if spec.msg_type == "sensor_msgs/msg/Joy":
        msg = Joy(axes=[0.5, -1.0], buttons=[1, 0, 1])
        return msg, lambda m: (list(m.buttons) == [1, 0, 1] and list(m.axes) == [0.5, -1.0]) \
            or pytest.fail(str(m))
    if spec.msg_type == "rosgraph_msgs/msg/Clock":
        return Clock(clock=ns_to_stamp(123_456_789_012)), \
            lambda m: stamp_to_ns(m.clock) == 123_456_789_012 or pytest.fail(str(m))
    if key == "lockstep/hold":
        hold = SimHold(2**61 + 1, 5, 2**40 + 3, {"joint_states": 2**40,
                                                 "head_camera/image": 2**40 - 7})
        return encode_hold(hold), lambda m: decode_hold(m) == hold or pytest.fail(str(m))
    if key == "lockstep/permit":
        permit = Permit(2**61 + 1, 5, 2**40 + 3, {"left_arm/ee_command": 2**40})
        return encode_permit(permit), lambda m: decode_permit(m) == permit or pytest.fail(str(m))
    if spec.msg_type == "diagnostic_msgs/msg/DiagnosticArray":
        status = EpisodeStatus("multi_object_grasping", 7, tuple(f"s{i}" for i in range(8)),
                               (False, True, False, True, True, True, True, True), False,
                               episode_start_ns=5, stamp_ns=9,
                               completed_ns=(-1, 7, -1, 8, 8, 8, 9, 9))
        return encode_episode_status(status), \
            lambda m: decode_episode_status(m) == status or pytest.fail(str(m))
    raise AssertionError(f"no sample for {spec.msg_type}")


def test_every_contract_type_has_a_sample():
    for key in TOPICS:
        msg, _ = sample(key)
        assert isinstance(msg, message_class(TOPICS[key].msg_type))


@pytest.mark.parametrize("key", sorted(TOPICS))
def test_round_trip_through_dds(ros, key):
    spec = TOPICS[key]
    msg, check = sample(key)
    inbox = ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec))
    pub = ros.publisher(spec.name, spec.msg_type, qos_for(spec))
    ros.wait_for_subscribers(pub)
    received = ros.publish_until(pub, msg, inbox, timeout=15.0)
    check(received[0])


def test_instruction_is_latched_for_late_subscribers(ros):
    spec = TOPICS["instruction"]
    pub = ros.publisher(spec.name, spec.msg_type, qos_for(spec))
    pub.publish(String(data="retrieve the postcard"))
    inbox = ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec))
    assert inbox.wait_for(1, timeout=10.0)[0].data == "retrieve the postcard"


def test_a_process_holds_one_domain_however_often_it_claims():
    """A CLI's main run inside this test process must not move later nodes and subprocesses
    onto another domain than the test's own."""
    import os

    from conftest import DOMAIN_ID
    from star_msgs_py.runtime import claim_domain_id

    assert claim_domain_id() == DOMAIN_ID
    assert os.environ["ROS_DOMAIN_ID"] == str(DOMAIN_ID)
