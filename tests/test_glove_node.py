"""The glove teleoperation node over real DDS: engage, retargeted hand commands, jump-free arm
clutch, glove silence holds, NaN rejection, and the paddle's episode service calls."""
import threading
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState, Joy
from std_srvs.srv import Trigger

from star_msgs_py.contract import SERVICES, hand_joint_names
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.contract import topic
from star_teleop.glove.model import GloveKinematics
from star_teleop.glove_node import GloveTeleopNode
from star_teleop.motions import HandMotionGenerator
from star_teleop.retarget.hand_kinematics import HandKinematics
from star_teleop.retarget.solver import Retargeter
from star_teleop.teleop_config import load_teleop_config

SIDE = "right"
EE_POSE = np.array([0.40, -0.25, 0.95, 0.0, 0.0, 0.0, 1.0])
TRACKER = np.array([1.0, 0.5, 1.2, 0.0, 0.0, 0.0, 1.0])


class Operator:
    """Stands in for the glove driver, tracker and robot state: publishes at ~60 Hz."""

    def __init__(self, ros):
        self.glove = GloveKinematics(SIDE)
        self.angles = HandMotionGenerator(self.glove).keypose("power_grasp")
        self.tracker = TRACKER.copy()
        self.glove_on = True
        self.pub_glove = ros.publisher(topic(f"glove/{SIDE}").name, JointState, qos_for(topic(f"glove/{SIDE}")))
        self.pub_tracker = ros.publisher(topic(f"tracker/{SIDE}").name, "geometry_msgs/msg/PoseStamped",
                                         qos_for(topic(f"tracker/{SIDE}")))
        self.pub_ee = ros.publisher(topic(f"{SIDE}_arm/ee_pose").name, "geometry_msgs/msg/PoseStamped",
                                    qos_for(topic(f"{SIDE}_arm/ee_pose")))
        self.pub_paddle = ros.publisher(topic("paddle").name, Joy, qos_for(topic("paddle")))
        self.ros = ros
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            if self.glove_on:
                self.pub_glove.publish(encode_joint_state(self.glove.joint_names, self.angles))
            self.pub_tracker.publish(encode_pose(self.tracker))
            self.pub_ee.publish(encode_pose(EE_POSE, frame_id="base_link"))
            time.sleep(1 / 60)

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=2)

    def press(self, button, count=6):
        """Release, press, release button ``button`` (Joy is reliable; wait for the match)."""
        self.ros.wait_for_subscribers(self.pub_paddle)
        for state in (0, 1, 0):
            buttons = [0] * 5
            buttons[button] = state
            self.pub_paddle.publish(Joy(buttons=buttons))
            time.sleep(0.1)


@pytest.fixture
def teleop(ros):
    node = ros.add(GloveTeleopNode(context=ros.context,
                                   parameter_overrides=[Parameter("sides", value=[SIDE])]))
    operator = Operator(ros).start()
    hand = ros.subscribe(topic(f"{SIDE}_hand/joint_command").name, JointState,
                         subscriber_qos(topic(f"{SIDE}_hand/joint_command")))
    arm = ros.subscribe(topic(f"{SIDE}_arm/ee_command").name, "geometry_msgs/msg/PoseStamped",
                        subscriber_qos(topic(f"{SIDE}_arm/ee_command")))
    yield node, operator, hand, arm
    operator.stop()


def expected_hand_command(angles):
    glove, kin = GloveKinematics(SIDE), HandKinematics(SIDE)
    retargeter = Retargeter(kin, load_teleop_config().retarget)
    fingertips = glove.fingertips(angles)
    for _ in range(40):
        q = retargeter.retarget(*fingertips)
    return q


def test_engaged_teleop_retargets_the_glove_and_engages_the_arm_without_a_jump(ros, teleop):
    node, operator, hand, arm = teleop
    ros.wait_until(lambda: node.stats(SIDE).solved > 10, 15, "glove frames solved")
    time.sleep(0.3)
    assert len(hand) == 0 and len(arm) == 0, "nothing moves before the operator engages"
    operator.press(node.config.paddle.buttons["engage"])
    first_arm = arm.wait_for(1, timeout=10)[0]
    assert np.linalg.norm(decode_pose(first_arm)[:3] - EE_POSE[:3]) < 1e-3     # no jump
    hand.wait_for(20, timeout=10)
    command = hand.last
    assert list(command.name) == hand_joint_names(SIDE)
    np.testing.assert_allclose(decode_joint_state(command, hand_joint_names(SIDE)),
                               expected_hand_command(operator.angles), atol=2e-3)
    # The tracker moves 5 cm along x: the end effector follows by 5 cm.
    operator.tracker = TRACKER + [0.05, 0, 0, 0, 0, 0, 0]
    ros.wait_until(lambda: abs(decode_pose(arm.last)[0] - (EE_POSE[0] + 0.05)) < 1e-6, 10,
                   "end effector following the tracker")
    assert arm.last.header.frame_id == "base_link"


def test_glove_silence_holds_the_last_command_and_warns(ros, teleop, capfd):
    node, operator, hand, arm = teleop
    operator.press(node.config.paddle.buttons["engage"])
    hand.wait_for(10, timeout=15)
    operator.glove_on = False
    time.sleep(0.3)                                     # > 100 ms of silence
    last_live = hand.last
    held_before = node.stats(SIDE).held
    hand.clear()
    ros.wait_until(lambda: node.stats(SIDE).held >= held_before + 5, 10,
                   "the hold to keep commanding")
    hand.wait_for(3, timeout=5)
    np.testing.assert_array_equal(hand.last.position, last_live.position)
    operator.tracker = TRACKER + [0.2, 0, 0, 0, 0, 0, 0]
    time.sleep(0.3)
    assert np.linalg.norm(decode_pose(arm.last)[:3] - EE_POSE[:3]) < 1e-3, "the arm holds too"
    assert "holding the last commands" in capfd.readouterr().err
    operator.glove_on = True                            # the glove comes back: live again
    solved = node.stats(SIDE).solved
    ros.wait_until(lambda: node.stats(SIDE).solved > solved + 5, 10, "solving again")


def test_nan_and_incomplete_glove_messages_are_rejected_and_the_node_keeps_serving(ros, teleop):
    node, operator, hand, arm = teleop
    operator.press(node.config.paddle.buttons["engage"])
    hand.wait_for(5, timeout=15)
    operator.glove_on = False
    names = operator.glove.joint_names
    bad = [JointState(name=names, position=[float("nan")] * len(names)),
           JointState(name=names[:5], position=[0.1] * 5)]
    for msg in bad:                    # the glove topic is best effort: resend until rejected
        before = node.stats(SIDE).rejected
        ros.publish_while(operator.pub_glove, msg, lambda b=before: node.stats(SIDE).rejected == b,
                          10, "rejection of a bad glove message")
    ros.wait_until(lambda: node.stats(SIDE).rejected >= 2, 10, "both bad messages rejected")
    for msg in hand.messages[-5:]:
        assert np.all(np.isfinite(msg.position))
    operator.glove_on = True
    count = len(hand)
    hand.wait_for(count + 10, timeout=10)
    assert np.all(np.isfinite(hand.last.position))


def test_episode_buttons_fail_clearly_without_a_recorder_and_call_it_when_present(ros, teleop, capfd):
    node, operator, hand, arm = teleop
    buttons = node.config.paddle.buttons
    operator.press(buttons["start_episode"])
    ros.wait_until(lambda: "is not available" in capfd.readouterr().err, 10,
                   "the 'recorder not available' error")
    solved = node.stats(SIDE).solved
    ros.wait_until(lambda: node.stats(SIDE).solved > solved + 5, 10, "the node still solving")
    called = threading.Event()

    def start_episode(request, response):
        called.set()
        response.success, response.message = True, "episode 0 started"
        return response
    ros.probe.create_service(Trigger, SERVICES["recorder/start"].name, start_episode)
    ros.wait_until(lambda: node.episode_clients["start_episode"].service_is_ready(), 10,
                   "the recorder service to appear")
    operator.press(buttons["start_episode"])
    assert called.wait(10), "the paddle's start press reaches the recorder"


def test_a_glove_frame_that_jumps_is_held_and_logged(ros, teleop, capfd):
    """One glove frame whose fingertips lie far from their neighbours' (a tracking glitch): the
    retargeter holds those fingertips for that frame and the node says so, throttled."""
    node, operator, hand, arm = teleop
    operator.press(node.config.paddle.buttons["engage"])
    hand.wait_for(5, timeout=15)
    operator.glove_on = False                              # frames by hand from here
    generator = HandMotionGenerator(operator.glove)
    steady, far = generator.keypose("pinch"), generator.keypose("power_grasp")
    names = operator.glove.joint_names

    def send(angles):
        solved = node.stats(SIDE).solved
        operator.pub_glove.publish(encode_joint_state(names, angles))
        ros.wait_until(lambda: node.stats(SIDE).solved > solved, 10, "that frame solved")
    for _ in range(5):
        send(steady)
    jumped = node.stats(SIDE).jumped_fingertips
    send(far)                                              # the glitch
    send(steady)
    assert node.stats(SIDE).jumped_fingertips == jumped + 1
    assert "in a frame (tracking glitch?)" in capfd.readouterr().err
