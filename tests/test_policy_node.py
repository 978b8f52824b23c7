"""The policy node on real rclpy + Fast DDS: commands at its rate in sim time against the real
sim node, holding on stale streams, refusing NaN chunks and bad messages, the per-tick step
limit, and the ``enabled`` switch."""
import threading
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from policy_fixtures import tiny_checkpoint
from star_msgs_py.contract import CAMERAS, SIDES, TOPICS, hand_joint_names
from star_msgs_py.joint_codec import decode_joint_state
from star_msgs_py.pose_codec import decode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.stamps import stamp_to_ns
from star_policy.infer_node import PolicyNode
from star_sim_bridge.sim_node import SimNode
from star_teleop.recording.synthetic_traffic import ContractTrafficPublisher, SyntheticRobot

OBSERVATIONS = [f"{c}/image" for c in CAMERAS] + [f"{s}_hand/tactile" for s in SIDES] + \
    ["joint_states", "left_arm/ee_pose", "right_arm/ee_pose", "instruction"]


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("policy_ckpt")
    return {"small": tiny_checkpoint(root / "small"), "nan": tiny_checkpoint(root / "nan", nan=True),
            "large": tiny_checkpoint(root / "large", position_m=0.05, joint_rad=0.3)}


def inbox(ros, key):
    spec = TOPICS[key]
    return ros.subscribe(spec.name, spec.msg_type, subscriber_qos(spec))


def warnings_about(log, text):
    return [m.msg for m in log.messages if m.level == Log.WARN and text in m.msg]


def start_policy(ros, checkpoint, **params):
    values = {"checkpoint": str(checkpoint), **params}
    return ros.add(PolicyNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()]))


class Traffic:
    """Synthetic observation streams (wall-clock stamps) published in background threads until
    stopped; the cameras can be stopped on their own."""

    def __init__(self, ros):
        robot = SyntheticRobot(seed=0, image_scale=0.25)
        cameras = [k for k in OBSERVATIONS if k.endswith("/image")]
        self.cameras = ContractTrafficPublisher(ros.probe, cameras, robot)
        self.rest = ContractTrafficPublisher(ros.probe, [k for k in OBSERVATIONS
                                                         if k not in cameras], robot)
        self.stop_cameras, self.stop_rest = threading.Event(), threading.Event()
        self.threads = []

    def start(self):
        for pub, stop in ((self.cameras, self.stop_cameras), (self.rest, self.stop_rest)):
            pub.wait_for_subscribers(30.0)
            thread = threading.Thread(target=pub.run, kwargs={"stop": stop}, daemon=True)
            thread.start()
            self.threads.append(thread)
        return self

    def stop(self):
        self.stop_cameras.set()
        self.stop_rest.set()
        for thread in self.threads:
            thread.join()


@pytest.fixture
def traffic(ros):
    """The observation streams, stopped at teardown whatever the test did."""
    streams = Traffic(ros)
    yield streams
    streams.stop()


def test_commands_at_its_rate_in_sim_time_against_the_sim(ros, checkpoints):
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("task", value="multi_object_grasping"), Parameter("realtime", value=True),
        Parameter("render_width", value=64), Parameter("render_height", value=64)]))
    try:
        ee = {s: inbox(ros, f"{s}_arm/ee_command") for s in SIDES}
        hands = {s: inbox(ros, f"{s}_hand/joint_command") for s in SIDES}
        policy = start_policy(ros, checkpoints["small"], use_sim_time=True)
        ee["left"].wait_for(90, timeout=120.0)
        hands["right"].wait_for(60, timeout=30.0)
    finally:
        sim.runner.stop()
        time.sleep(0.3)
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in ee["left"].messages])
    assert np.all(np.diff(stamps) > 0)
    assert stamps[-1] <= sim.runner.sim.time_ns                  # stamped in sim time
    window = stamps[-60:]
    rate = (len(window) - 1) / ((window[-1] - window[0]) / 1e9)
    assert 27.0 <= rate <= 33.0, rate                            # 30 Hz +- 10 % in sim time
    msg = ee["right"].last
    assert msg.header.frame_id == "base_link" and np.isfinite(decode_pose(msg)).all()
    names = hands["left"].last.name
    assert list(names) == hand_joint_names("left")
    assert np.isfinite(decode_joint_state(hands["left"].last, names)).all()
    assert not sim.rejected, sim.rejected                        # the sim took every command
    assert policy.controller.counts["chunks"] >= 2 and policy.worker.inference_s


def test_holds_on_stale_cameras_and_rejects_bad_messages(ros, checkpoints, traffic):
    log = ros.subscribe("/rosout", Log, 100)
    ee = inbox(ros, "left_arm/ee_command")
    policy = start_policy(ros, checkpoints["small"], **{    # only the cameras can go stale here
        "max_age_s.cameras": 0.15, "max_age_s.joint_states": 1.0, "max_age_s.ee_pose": 1.0,
        "max_age_s.tactile": 1.0})
    traffic.start()
    ee.wait_for(20, timeout=60.0)
    traffic.stop_cameras.set()
    bad = JointState(name=[n for s in SIDES for n in hand_joint_names(s)],
                     position=[float("nan")] * 20)
    pub = ros.publisher(TOPICS["joint_states"].name, JointState, qos_for(TOPICS["joint_states"]))
    ros.wait_until(lambda: policy.rejected.get("joint_states", 0) >= 1 or pub.publish(bad),
                   timeout=10.0, what="the NaN joint state to be rejected")
    ros.wait_until(lambda: warnings_about(log, "camera/image: "), timeout=10.0,
                   what="a stale-camera warning")
    held = policy.controller.counts["held_ticks"]
    ros.wait_until(lambda: policy.controller.counts["held_ticks"] > held + 10, timeout=10.0,
                   what="ticks held for the stale cameras")
    stale = [w for w in warnings_about(log, "stale or missing observation") if "ms old" in w]
    traffic.stop()
    assert stale and all("camera/image" in w for w in stale)
    assert warnings_about(log, "joint_states message rejected")
    held = [decode_pose(m) for m in ee.messages[-10:]]
    assert all(np.array_equal(h, held[0]) for h in held)        # the last command, repeated


def test_nan_model_output_is_refused_and_nothing_is_commanded(ros, checkpoints, traffic):
    log = ros.subscribe("/rosout", Log, 100)
    ee = inbox(ros, "left_arm/ee_command")
    policy = start_policy(ros, checkpoints["nan"])
    traffic.start()
    ros.wait_until(lambda: policy.controller.counts["refused_chunks"] >= 3, timeout=60.0,
                   what="three refused chunks")
    traffic.stop()
    assert len(ee) == 0
    assert any("NaN" in w for w in warnings_about(log, "refused, holding the last command"))


def test_step_limit_bounds_every_command_and_enabled_switches(ros, checkpoints, traffic):
    ee = inbox(ros, "left_arm/ee_command")
    hand = inbox(ros, "left_hand/joint_command")
    policy = start_policy(ros, checkpoints["large"], **{"limits.max_ee_step_m": 0.002,
                                                       "limits.max_joint_step_rad": 0.01})
    traffic.start()
    ee.wait_for(40, timeout=60.0)
    hand.wait_for(40, timeout=10.0)
    policy.set_parameters([Parameter("enabled", value=False)])
    count = len(ee)
    time.sleep(0.3)
    assert len(ee) <= count + 1                                  # disabled: nothing more
    policy.set_parameters([Parameter("enabled", value=True)])
    ee.wait_for(count + 10, timeout=30.0)                        # afresh from new observations
    traffic.stop()
    positions = np.array([decode_pose(m)[:3] for m in ee.messages[:count]])
    # float32 commands: the synthetic poses sit ~500 m out, where float32 resolves ~3e-5 m
    assert np.linalg.norm(np.diff(positions, axis=0), axis=1).max() <= 0.002 + 1e-4
    joints = np.array([decode_joint_state(m, hand_joint_names("left")) for m in hand.messages[:count]])
    assert np.abs(np.diff(joints, axis=0)).max() <= 0.01 + 1e-6
    assert policy.controller.counts["limited_ticks"] > 10
