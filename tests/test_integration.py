"""The stack's parts together over real DDS: generated glove sessions teleoperate the simulated
robot, and the paddle drives the real recorder's episodes."""
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, Joy

from star_msgs_py.contract import hand_joint_names, topic
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_sim_bridge.sim_node import SimNode
from star_teleop.glove.model import GloveKinematics
from star_teleop.glove_node import GloveTeleopNode
from star_teleop.motions import HandMotionGenerator
from star_teleop.record_node import RecorderNode
from star_teleop.replay_node import ReplayNode
from star_teleop.teleop_config import load_teleop_config

from recorder_helpers import recorder_parameters

SIDE = "right"
INDEX = hand_joint_names(SIDE).index(f"{SIDE}_index_mcp")


@pytest.fixture
def sim(ros):
    node = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("task", value="postcard_retrieval"), Parameter("seed", value=0),
        Parameter("realtime", value=True), Parameter("render_width", value=64),
        Parameter("render_height", value=48)]))
    yield node
    node.runner.stop()
    time.sleep(0.5)   # let queued sim callbacks finish before the harness destroys the nodes


def test_a_generated_glove_session_teleoperates_the_simulated_robot(ros, sim):
    states = ros.subscribe(topic("joint_states").name, JointState, subscriber_qos(topic("joint_states")))
    commands = ros.subscribe(topic(f"{SIDE}_hand/joint_command").name, JointState,
                             subscriber_qos(topic(f"{SIDE}_hand/joint_command")))
    ee_commands = ros.subscribe(topic(f"{SIDE}_arm/ee_command").name, "geometry_msgs/msg/PoseStamped",
                                subscriber_qos(topic(f"{SIDE}_arm/ee_command")))
    ee_poses = ros.subscribe(topic(f"{SIDE}_arm/ee_pose").name, "geometry_msgs/msg/PoseStamped",
                             subscriber_qos(topic(f"{SIDE}_arm/ee_pose")))
    ee_poses.wait_for(1, timeout=30)
    teleop = ros.add(GloveTeleopNode(context=ros.context))
    for side, state in teleop.sides.items():   # the sim (and this test) hear every command
        listeners = 2 if side == SIDE else 1
        ros.wait_for_subscribers(state.hand_pub, listeners, timeout=30)
        ros.wait_for_subscribers(state.arm_pub, listeners, timeout=30)
    replay = ros.add(ReplayNode(context=ros.context, parameter_overrides=[
        Parameter("motion", value="session"), Parameter("duration_s", value=6.0),
        Parameter("delay_s", value=2.0)]))
    assert replay.finished.wait(60), "the generated session played to its end"
    assert teleop.engaged, "the session's paddle press engaged the teleop"
    commanded = np.array([decode_joint_state(m, hand_joint_names(SIDE))[INDEX] for m in commands.messages])
    # The teleop retargets the latest glove sample (a loaded machine skips stale ones), so the
    # command count depends on the machine; the motion's range does not.
    assert len(commanded) > 10 and np.ptp(commanded) > 0.3, "the session flexes the index finger"

    def simulated_index(msg):
        return decode_joint_state(msg, [f"{SIDE}_index_mcp"])[0]
    # All nodes share this process, so the sim may work through its command backlog late.
    ros.wait_until(lambda: abs(simulated_index(states.last) - commanded[-1]) < 0.1, 30,
                   "the simulated hand to settle on the last command")
    assert sum(sim.rejected.values()) == 0, f"the sim rejected commands: {dict(sim.rejected)}"
    # The hand followed the commands over their range, not only at the end.
    followed = max(simulated_index(m) for m in states.messages)
    assert followed > commanded.min() + 0.6 * np.ptp(commanded)
    # The arm follows the tracker from where it was when the operator engaged (no jump).
    first, last = decode_pose(ee_commands.messages[0]), decode_pose(ee_commands.last)
    pose_at_engage = decode_pose(ee_poses.messages[0])
    assert np.linalg.norm(first[:3] - pose_at_engage[:3]) < 0.02
    assert np.linalg.norm(last[:3] - first[:3]) > 0.01, "the tracker path moves the arm"
    ros.wait_until(lambda: np.linalg.norm(decode_pose(ee_poses.last)[:3] - last[:3]) < 0.01, 30,
                   "the arm to reach the last ee_command")


def test_the_paddle_records_an_episode_with_the_real_recorder(ros, tmp_path):
    recorder = ros.add(RecorderNode(context=ros.context,
                                    parameter_overrides=recorder_parameters(tmp_path)))
    teleop = ros.add(GloveTeleopNode(context=ros.context,
                                     parameter_overrides=[Parameter("sides", value=[SIDE])]))
    buttons = load_teleop_config().paddle.buttons
    glove = GloveKinematics(SIDE)
    angles = HandMotionGenerator(glove).keypose("pinch")
    pub = {key: ros.publisher(topic(key).name, cls, qos_for(topic(key)))
           for key, cls in ((f"glove/{SIDE}", JointState), (f"tracker/{SIDE}", "geometry_msgs/msg/PoseStamped"),
                            (f"{SIDE}_arm/ee_pose", "geometry_msgs/msg/PoseStamped"), ("paddle", Joy))}
    ros.wait_until(lambda: all(teleop.episode_clients[a].service_is_ready()
                               for a in ("start_episode", "stop_episode")), 20, "recorder services")

    def stream(seconds=30.0, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            pub[f"glove/{SIDE}"].publish(encode_joint_state(glove.joint_names, angles))
            pub[f"tracker/{SIDE}"].publish(encode_pose(np.array([1.0, 0.5, 1.2, 0, 0, 0, 1.0])))
            pub[f"{SIDE}_arm/ee_pose"].publish(encode_pose(np.array([0.4, -0.25, 0.95, 0, 0, 0, 1.0]),
                                                           frame_id="base_link"))
            time.sleep(1 / 60)

    def press(button):
        ros.wait_for_subscribers(pub["paddle"])
        for state in (0, 1, 0):
            values = [0] * 5
            values[button] = state
            pub["paddle"].publish(Joy(buttons=values))
            stream(0.1)

    press(buttons["engage"])
    press(buttons["start_episode"])
    ros.wait_until(lambda: recorder.recorder.recording is not None, 20, "the episode to start")
    hand_topic = topic(f"{SIDE}_hand/joint_command").name

    def hand_commands_received():
        progress = recorder.recorder.progress() or {}
        return progress[hand_topic].received if hand_topic in progress else 0
    stream(until=lambda: hand_commands_received() >= 30)
    press(buttons["stop_episode"])
    ros.wait_until(lambda: recorder.recorder.last_result is not None, 20, "the episode file to be sealed")

    files = list(tmp_path.glob("*/*_0.mcap"))
    assert len(files) == 1, files
    with open(files[0], "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        recorded = [msg for _, channel, _, msg in reader.iter_decoded_messages()
                    if channel.topic == hand_topic]
    assert len(recorded) >= 30, "the paddle-started episode holds the teleop's hand commands"
    assert list(recorded[-1].name) == hand_joint_names(SIDE)
