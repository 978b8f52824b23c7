"""Clock jumps on real rclpy + Fast DDS: the sim process restarts under a running policy node
(sim time starts again near 0) and the policy commands again from the new observations; the
recorder ends an episode whose clock jumped back; the glove node lets go of its arm clutch."""
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.clock import ClockChange
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from policy_fixtures import tiny_checkpoint
from recorder_helpers import TrafficPublisher, call_trigger, recorder_parameters
from test_glove_node import EE_POSE, SIDE, TRACKER, Operator
from test_recorder import read_mcap
from star_msgs_py.clock_jumps import (ACTIVATED, BACKWARD, DEACTIVATED, NEW_SOURCE, POLL_S,
                                      STAMPS, classify, watch_clock_jumps)
from star_msgs_py.contract import TOPICS, topic
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.joint_codec import encode_joint_state
from star_msgs_py.qos import CLOCK_QOS, subscriber_qos
from star_msgs_py.stamps import ns_to_stamp, stamp_to_ns
from star_policy.infer_node import PolicyNode
from star_teleop.glove_node import GloveTeleopNode
from star_teleop.record_node import RecorderNode
from star_teleop.recording.episode_metadata import EPISODE_RECORD, last_record

SIM = [sys.executable, "-m", "star_sim_bridge.sim_node", "--ros-args", "-p", "realtime:=true",
       "-p", "task:=multi_object_grasping", "-p", "render_width:=64", "-p", "render_height:=64"]


def test_backward_jumps_and_clock_switches_are_reported_forward_jumps_not():
    assert classify(ClockChange.ROS_TIME_NO_CHANGE, -5).kind == BACKWARD
    assert classify(ClockChange.ROS_TIME_NO_CHANGE, 10**9) is None
    assert classify(ClockChange.ROS_TIME_ACTIVATED, 0).kind == ACTIVATED
    assert classify(ClockChange.ROS_TIME_DEACTIVATED, 0).kind == DEACTIVATED
    assert "back 2.500 s" in classify(ClockChange.ROS_TIME_NO_CHANGE, -2_500_000_000).describe()


def inbox(ros, key):
    spec = TOPICS[key]
    return ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec))


class SimProcess:
    """``star_sim_bridge.sim_node`` in a process of its own (same ROS domain)."""

    def __init__(self):
        self.process = None

    def start(self):
        self.process = subprocess.Popen(SIM, env=dict(os.environ), stdout=subprocess.DEVNULL)

    def stop(self):
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


@pytest.fixture
def sim_process():
    sim = SimProcess()
    yield sim
    sim.stop()


def test_the_policy_commands_again_after_the_sim_restarts(ros, tmp_path, sim_process):
    log = ros.subscribe("/rosout", Log, 100)
    joints = inbox(ros, "joint_states")
    commands = inbox(ros, "left_arm/ee_command")
    sim_process.start()
    policy = ros.add(PolicyNode(context=ros.context, parameter_overrides=[
        Parameter("checkpoint", value=str(tiny_checkpoint(tmp_path / "ckpt"))),
        Parameter("use_sim_time", value=True)]))
    ros.wait_until(lambda: policy.controller.counts["chunks"] >= 3, timeout=120.0,
                   what="3 chunks from the first sim")
    # Sim time well past where the restarted sim starts, so old and new stamps cannot mix.
    ros.wait_until(lambda: joints.last is not None
                   and stamp_to_ns(joints.last.header.stamp) > 3e9, timeout=60.0,
                   what="3 s of sim time")
    sim_process.stop()
    # On a loaded machine the stopped sim's last messages are still being delivered for a while:
    # wait until none has come for a second, so none lands after the clear below.
    ros.wait_until(lambda: time.monotonic() - joints.receive_times[-1] > 1.0, timeout=60.0,
                   what="the stopped sim's last joint_states")
    old_end = stamp_to_ns(joints.last.header.stamp)
    chunks_before = policy.controller.counts["chunks"]
    timings_before = len(policy.controller.timings)

    def new_commands():          # first commands of chunks computed since the restart
        return [t.first_command_ns for t in list(policy.controller.timings)[timings_before:]
                if t.first_command_ns is not None]
    joints.clear()
    commands.clear()
    sim_process.start()
    joints.wait_for(1, timeout=120.0)
    first_new = min(stamp_to_ns(m.header.stamp) for m in joints.messages)
    assert first_new < old_end - 1e9                          # the new sim's time started anew
    ros.wait_until(lambda: bool(new_commands()), timeout=120.0,
                   what="a command from a chunk of the restarted sim's observations")
    first = min(new_commands())
    assert first_new <= first < old_end                       # stamped in the new sim time
    assert first - first_new <= 1e9, (first - first_new) / 1e9   # within 1 s of sim time
    assert policy.controller.counts["chunks"] > chunks_before
    ros.wait_until(lambda: any(stamp_to_ns(m.header.stamp) == first for m in commands.messages),
                   timeout=30.0, what="that command on left_arm/ee_command")
    jumps = [m.msg for m in log.messages if "jumped back" in m.msg and m.name == policy.get_name()]
    assert len(jumps) == 1 and "starting afresh" in jumps[0], jumps


class SimClock:
    """Publishes /clock from ``start_s``, 10 ms per 10 ms, in a thread; :meth:`jump_to` sets it."""

    def __init__(self, ros, start_s: float):
        self.pub = ros.publisher("/clock", Clock, CLOCK_QOS)
        self.now_ns = int(start_s * 1e9)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.pub.publish(Clock(clock=ns_to_stamp(self.now_ns)))
            self.now_ns += 10_000_000
            time.sleep(0.01)

    def jump_to(self, seconds: float):
        self.now_ns = int(seconds * 1e9)

    def stop(self):
        self._stop.set()
        self._thread.join()


@pytest.fixture
def sim_clock(ros):
    clocks = []

    def start(start_s):
        clocks.append(SimClock(ros, start_s))
        return clocks[-1]
    yield start
    for clock in clocks:
        clock.stop()


def test_the_recorder_ends_an_episode_whose_clock_jumps_back(ros, tmp_path, sim_clock):
    clock = sim_clock(100.0)
    # The traffic is stamped in wall time, the recorder runs on sim time: the mix its clock
    # check refuses at a start (test_recorder_clocks); switched off, as this is about jumps.
    node = ros.add(RecorderNode(context=ros.context, parameter_overrides=[
        *recorder_parameters(tmp_path), Parameter("use_sim_time", value=True),
        Parameter("max_clock_offset_s", value=0.0)]))
    ros.wait_until(lambda: node.get_clock().now().nanoseconds > 100e9, 20.0, "sim time")
    traffic = TrafficPublisher(ros, ["joint_states", "left_arm/ee_command"])
    traffic.wait_for_recorder()
    start = call_trigger(ros, "recorder/start")
    assert start.success, start.message
    traffic.publish(rounds=10)
    ros.wait_until(lambda: node.recorder.progress()[TOPICS["left_arm/ee_command"].name].received
                   == 10, 20.0, "10 commands received")
    clock.jump_to(1.0)
    ros.wait_until(lambda: node.recorder.last_result is not None, 20.0, "the episode to end")
    result = node.recorder.last_result
    assert result.outcome == "failed" and "jumped back" in result.reason, result.summary()
    assert call_trigger(ros, "recorder/stop").success is False    # refused: it has ended
    _, _, metadata, messages = read_mcap(start.message)
    episode = last_record(metadata, EPISODE_RECORD)
    assert episode["outcome"] == "failed" and "jumped back" in episode["reason"]
    start_ns, stop_ns = int(episode["start_time_ns"]), int(episode["stop_time_ns"])
    assert 100e9 <= start_ns < stop_ns < 200e9                 # both on the old clock
    assert all(start_ns <= m.log_time <= stop_ns for _, m, _ in messages)
    again = call_trigger(ros, "recorder/start")                  # a fresh episode, new clock
    assert again.success, again.message
    stop = call_trigger(ros, "recorder/stop")
    assert stop.success, stop.message
    fresh = last_record(read_mcap(again.message)[2], EPISODE_RECORD)
    assert 1e9 <= int(fresh["start_time_ns"]) < 50e9


class MovedRobot(Operator):
    """The operator of test_glove_node; the end effector is at ``self.ee`` (settable)."""

    def __init__(self, ros):
        super().__init__(ros)
        self.ee = EE_POSE.copy()

    def _run(self):
        while not self._stop.is_set():
            self.pub_glove.publish(encode_joint_state(self.glove.joint_names, self.angles))
            self.pub_tracker.publish(encode_pose(self.tracker))
            self.pub_ee.publish(encode_pose(self.ee, frame_id="base_link"))
            time.sleep(1 / 60)


def test_the_glove_node_reanchors_the_arm_after_the_clock_jumps_back(ros, sim_clock):
    clock = sim_clock(100.0)
    node = ros.add(GloveTeleopNode(context=ros.context, parameter_overrides=[
        Parameter("sides", value=[SIDE]), Parameter("use_sim_time", value=True)]))
    operator = MovedRobot(ros).start()
    try:
        arm = ros.subscribe(topic(f"{SIDE}_arm/ee_command").name, "geometry_msgs/msg/PoseStamped",
                            subscriber_qos(topic(f"{SIDE}_arm/ee_command")))
        ros.wait_until(lambda: node.stats(SIDE).solved > 10, 15, "glove frames solved")
        operator.press(node.config.paddle.buttons["engage"])
        operator.tracker = TRACKER + [0.05, 0, 0, 0, 0, 0, 0]
        ros.wait_until(lambda: arm.last is not None
                       and abs(decode_pose(arm.last)[0] - (EE_POSE[0] + 0.05)) < 1e-6, 10,
                       "the arm following the tracker")
        operator.ee = EE_POSE + [0.0, 0.1, -0.1, 0, 0, 0, 0]    # the restarted robot's pose
        time.sleep(0.2)       # a few old-clock commands with the old anchor (unchanged: engaged)
        assert abs(decode_pose(arm.last)[0] - (EE_POSE[0] + 0.05)) < 1e-6
        clock.jump_to(1.0)
        ros.wait_until(lambda: stamp_to_ns(arm.last.header.stamp) < 50e9
                       and np.linalg.norm(decode_pose(arm.last)[:3] - operator.ee[:3]) < 1e-6,
                       10, "the arm re-anchored at the new end-effector pose")
    finally:
        operator.stop()


def test_the_expert_plays_the_restarted_sims_episode(ros, sim_process):
    """The restarted sim's first episode starts at the same sim time as the old one's: unless the
    expert sees the restart it goes on with the old plan. Which sign it sees first depends on
    the load: its clock jumping back, a stamp going back, or (when the new sim was heard only
    after its time had passed the old) the new /clock publisher; it starts afresh once."""
    from star_sim_bridge.expert_node import ExpertNode

    log = ros.subscribe("/rosout", Log, 200)
    joints = inbox(ros, "joint_states")
    commands = inbox(ros, "left_arm/ee_command")
    sim_process.start()
    expert = ros.add(ExpertNode(context=ros.context, parameter_overrides=[
        Parameter("use_sim_time", value=True)]))

    def lines(text):
        return [m.msg for m in log.messages if m.name == expert.get_name() and text in m.msg]
    ros.wait_until(lambda: expert.playing is not None and len(commands) >= 10, timeout=120.0,
                   what="the expert playing the first sim's episode")
    first_start = expert.playing
    ros.wait_until(lambda: joints.last is not None
                   and stamp_to_ns(joints.last.header.stamp) > first_start + 2e9, timeout=60.0,
                   what="2 s of the episode")
    sim_process.stop()
    sim_process.start()
    ros.wait_until(lambda: len(lines("playing")) >= 2, timeout=120.0,
                   what="the expert planning the restarted sim's episode")
    commands.clear()
    ros.wait_until(lambda: len(commands) >= 10, timeout=60.0, what="commands of the new plan")
    plays, restarts = lines("playing"), lines("(sim restarted?)")
    assert len(plays) == 2 and len(restarts) == 1, (plays, restarts)
    assert "plans afresh" in restarts[0]
    assert expert.playing == first_start            # the same start stamp, planned afresh


class Watched:
    """A plain node on sim time whose ClockWatch restarts are counted."""

    def __init__(self, ros, name):
        self.ros = ros
        self.node = ros.node(name, parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.jumps = []
        self.watch = watch_clock_jumps(self.node, lambda jump: self.jumps.append(jump) or "ok")

    def now(self):
        return self.node.get_clock().now().nanoseconds

    def polled(self, times=2):
        """Wait until the watch looked the /clock publishers up ``times`` more times."""
        target = self.watch.polls + times
        self.ros.wait_until(lambda: self.watch.polls >= target, 20.0, "publisher look-ups")


def replace_clock(ros, old, sim_clock, start_s):
    """The old /clock publisher gone (its process ended), a new one publishing from start_s."""
    old.stop()
    ros.probe.destroy_publisher(old.pub)
    return sim_clock(start_s)


def test_a_new_clock_publisher_ahead_of_the_old_time_is_a_restart(ros, sim_clock):
    """The restarted sim heard only once its time had passed the old one: no backward jump, but
    the /clock publisher was replaced: one restart, reported as such."""
    old = sim_clock(100.0)
    watched = Watched(ros, "watched_source")
    ros.wait_until(lambda: watched.now() > 100e9, 20.0, "sim time")
    watched.polled()                                 # the old publisher is the one followed
    replace_clock(ros, old, sim_clock, 150.0)        # ahead of the old time
    ros.wait_until(lambda: watched.jumps, 20.0, "the restart reported")
    ros.wait_until(lambda: watched.now() > 150e9, 20.0, "the new time")
    watched.polled()
    assert [j.kind for j in watched.jumps] == [NEW_SOURCE]


def test_a_stamp_going_back_is_a_restart_and_its_clock_jump_the_same_one(ros, sim_clock):
    """A restarted sim's sample can arrive before its first /clock: reported from the stamp; the
    clock jumping back from where it stood then, and the new publisher, are the same restart.
    A later jump back is a new one."""
    old = sim_clock(100.0)
    watched = Watched(ros, "watched_stamps")
    ros.wait_until(lambda: watched.now() > 100e9, 20.0, "sim time")
    watched.watch.stamp("joint_states", watched.now())
    old.stop()                                       # the old sim is gone: its clock stands
    watched.polled()                                 # (its last message taken)
    watched.watch.stamp("joint_states", 1_000_000_000)   # the new sim's first sample
    assert [j.kind for j in watched.jumps] == [STAMPS] and watched.jumps[0].back_ns > 99e9
    assert watched.jumps[0].source == "joint_states" and watched.jumps[0].delta_ns == 0
    watched.watch.stamp("joint_states", 1_100_000_000)
    new = replace_clock(ros, old, sim_clock, 1.0)    # its clock, behind the old
    ros.wait_until(lambda: watched.now() < 50e9, 20.0, "the new time")
    watched.polled(3)
    assert len(watched.jumps) == 1
    new.jump_to(0.5)
    ros.wait_until(lambda: len(watched.jumps) == 2, 20.0, "the next jump")
    assert watched.jumps[1].kind == BACKWARD
