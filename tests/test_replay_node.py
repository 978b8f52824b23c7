"""The replay node: glove, tracker and paddle streams from an MCAP file at their recorded pace,
and a generated session; both over real DDS."""
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Joy

from star_msgs_py.contract import topic
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.stamps import stamp_to_ns
from star_teleop.glove_node import GloveTeleopNode
from star_teleop.replay_node import STREAMS, ReplayNode

GLOVE_NAMES = [f"right_glove_j{i}" for i in range(3)]


def subscribe_all(ros):
    """An inbox on every replayed stream: the node waits for a subscriber on each before it
    plays, so a stream nobody hears would hold the start back by ``wait_for_subscribers_s``."""
    return {key: ros.subscribe(topic(key).name, topic(key).msg_type, subscriber_qos(topic(key)))
            for key in STREAMS}


def write_session(path, count=30, period_s=0.02):
    """A small MCAP the way rosbag2 lays it out: ros2msg schemas, CDR messages, log times."""
    with open(path, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="ros2", library="test")
        channels = {}
        for key, type_name in (("glove/right", "sensor_msgs/msg/JointState"),
                               ("tracker/right", "geometry_msgs/msg/PoseStamped"),
                               ("paddle", "sensor_msgs/msg/Joy"),
                               ("left_hand/tactile", "sensor_msgs/msg/PointCloud2")):
            schema = writer.register_schema(type_name, "ros2msg", b"")
            channels[key] = writer.register_channel(topic(key).name, "cdr", schema)
        t0 = 1_000_000_000
        for k in range(count):
            stamp = t0 + int(k * period_s * 1e9)
            glove = encode_joint_state(GLOVE_NAMES, np.full(3, 0.01 * k), stamp_ns=stamp)
            pose = encode_pose(np.array([0.1 * k, 0, 0, 0, 0, 0, 1.0]), stamp_ns=stamp)
            for key, msg in (("glove/right", glove), ("tracker/right", pose),
                             ("paddle", Joy(buttons=[k % 2, 0, 0, 0, 0]))):
                writer.add_message(channels[key], log_time=stamp, data=serialize_message(msg),
                                   publish_time=stamp)
        writer.finish()


def test_replays_an_mcap_in_order_at_its_pace(ros, tmp_path):
    path = tmp_path / "session_0.mcap"
    write_session(path)
    inboxes = subscribe_all(ros)
    glove, paddle = inboxes["glove/right"], inboxes["paddle"]
    node = ros.add(ReplayNode(context=ros.context, parameter_overrides=[
        Parameter("mcap_path", value=str(path)), Parameter("restamp", value=False),
        Parameter("delay_s", value=2.0)]))
    assert node.finished.wait(20)
    assert node.published == {"glove/left": 0, "glove/right": 30, "tracker/left": 0,
                              "tracker/right": 30, "paddle": 30}
    messages = glove.wait_for(25, timeout=10)              # best effort: allow a few losses
    values = [decode_joint_state(m, GLOVE_NAMES)[0] for m in messages]
    assert values == sorted(values), "replayed in recorded order"
    arrival = np.array(glove.receive_times)
    assert arrival[-1] - arrival[0] > 0.4, "paced like the recording (30 x 20 ms)"
    assert messages[0].header.stamp.sec == 1                # restamp:=false keeps the stamps
    paddle.wait_for(25, timeout=10)


def test_generated_session_drives_every_stream(ros):
    inboxes = subscribe_all(ros)
    before = ros.probe.get_clock().now().nanoseconds
    node = ros.add(ReplayNode(context=ros.context, parameter_overrides=[
        Parameter("motion", value="session"), Parameter("duration_s", value=1.0),
        Parameter("rate_hz", value=30.0), Parameter("delay_s", value=2.0)]))
    assert node.finished.wait(20)
    for key, inbox in inboxes.items():
        inbox.wait_for(3, timeout=10)
    assert len(inboxes["glove/left"].last.name) == 21
    now = ros.probe.get_clock().now().nanoseconds
    assert before <= stamp_to_ns(inboxes["glove/right"].last.header.stamp) <= now, "restamped"


def test_replay_needs_exactly_one_source(ros):
    with pytest.raises(ValueError, match="exactly one"):
        ReplayNode(context=ros.context)


def run_replay(*parameters: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """star-replay as a user runs it, in its own process; it must end by itself."""
    args = [a for p in parameters for a in ("-p", p)]
    return subprocess.run([str(Path(sys.executable).parent / "star-replay"), "--ros-args", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_star_replay_exits_once_the_replay_finished():
    result = run_replay("motion:=session", "duration_s:=0.5", "delay_s:=0.0",
                        "wait_for_subscribers_s:=0.0")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "replay finished" in result.stderr


def test_star_replay_of_a_broken_file_exits_with_status_1(tmp_path):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    result = run_replay(f"mcap_path:={broken}", "delay_s:=0.0", "wait_for_subscribers_s:=0.0")
    assert result.returncode == 1, result.stderr[-2000:]
    assert "replay failed" in result.stderr


def test_replays_engage_the_glove_node_explicitly(ros):
    """Two replays one after the other both leave teleoperation engaged (a toggled engage
    press in each used to disengage it on the second); the paddle still toggles it."""
    glove = ros.add(GloveTeleopNode(context=ros.context))
    subscribe_all(ros)
    assert not glove.engaged
    for _ in range(2):
        replay = ros.add(ReplayNode(context=ros.context, parameter_overrides=[
            Parameter("motion", value="session"), Parameter("duration_s", value=0.8),
            Parameter("delay_s", value=0.0)]))
        assert replay.finished.wait(30)
        assert replay.published["paddle"] > 0
        ros.wait_until(lambda: glove.engaged, 10, "engaged by the replay")
        assert glove.get_parameter("engaged").value is True
    paddle = ros.publisher(topic("paddle").name, Joy, qos_for(topic("paddle")))
    ros.wait_for_subscribers(paddle)
    engage = glove.config.paddle.buttons["engage"]
    for state in (0, 1, 0):                               # the operator's press toggles
        buttons = [0] * 5
        buttons[engage] = state
        paddle.publish(Joy(buttons=buttons))
        time.sleep(0.1)
    ros.wait_until(lambda: not glove.engaged, 10, "disengaged by the paddle")
    ros.wait_until(lambda: glove.get_parameter("engaged").value is False, 10, "parameter follows")
