"""The sim node on real rclpy + Fast DDS: every contract topic at its rate in sim time, hand,
arm and base commands, bad input that never stops it, and the reset service."""
import math
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import PoseStamped, Twist
from sensor_msgs.msg import JointState

from star_msgs_py import contract
from star_msgs_py.contract import CAMERAS, SIDES, TOPICS, hand_joint_names
from star_msgs_py.episode_codec import decode_episode_status
from star_msgs_py.image_codec import decode_image, intrinsics
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.stamps import stamp_to_ns
from star_msgs_py.tactile_codec import decode_tactile
from star_sim_bridge.sim_node import SimNode

PUBLISHED = [k for k, s in TOPICS.items()
             if not k.startswith(("glove/", "tracker/", "lockstep/")) and s.qos != "command"]
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                      reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.fixture
def start_sim(ros):
    """Start a sim node (small camera images) in the test's harness; at teardown its loop stops
    first, so no callbacks are still queued when the harness destroys the nodes."""
    nodes = []

    def start(realtime: bool, task: str = "earbud_flipping") -> SimNode:
        overrides = [Parameter("task", value=task), Parameter("seed", value=0),
                     Parameter("realtime", value=realtime), Parameter("render_width", value=64),
                     Parameter("render_height", value=48)]
        nodes.append(ros.add(SimNode(context=ros.context, parameter_overrides=overrides)))
        return nodes[-1]
    yield start
    for node in nodes:
        node.runner.stop()
    time.sleep(0.5)


def subscribe(ros, key: str):
    """An inbox on a contract topic; sensor and state topics keep everything that arrives."""
    spec = TOPICS[key]
    qos = KEEP_ALL if spec.qos in ("sensor", "state") else subscriber_qos(spec)
    return ros.subscribe(spec.name, spec.msg_type, qos)


def command_publisher(ros, key: str):
    spec = TOPICS[key]
    return ros.publisher(spec.name, spec.msg_type, qos_for(spec))


def stamp(msg) -> int:
    return stamp_to_ns(msg.clock if hasattr(msg, "clock") else msg.header.stamp)


def test_every_contract_topic_at_its_rate_with_monotonic_stamps(ros, start_sim):
    inboxes = {k: subscribe(ros, k) for k in PUBLISHED}
    node = start_sim(realtime=True)
    ros.wait_until(lambda: len(inboxes["joint_states"]) >= 250, timeout=60.0,
                   what="2.5 s of sim time on /joint_states")
    node.runner.stop()                      # freeze, then read everything that arrived
    time.sleep(0.5)
    for key in PUBLISHED:
        msgs = inboxes[key].messages
        assert msgs, f"nothing on {TOPICS[key].name}"
        if key == "instruction":
            assert msgs[-1].data == "flip the earbud over with the thumb and index finger"
            continue
        stamps = np.array([stamp(m) for m in msgs])
        assert np.all(np.diff(stamps) > 0), f"{key}: stamps not strictly increasing"
        rate = TOPICS[key].rate_hz
        if rate is None or key == "clock":
            continue
        measured = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1e9)
        assert measured == pytest.approx(rate, rel=0.10), f"{key}: {measured:.1f} Hz in sim time"
    joint = inboxes["joint_states"].last
    assert set(hand_joint_names("left") + hand_joint_names("right")) <= set(joint.name)
    assert len(joint.name) == 57 and len(joint.velocity) == 57
    for side in SIDES:
        forces, positions = decode_tactile(inboxes[f"{side}_hand/tactile"].last)
        assert forces.shape == (268,) and np.all(forces < 0.1)      # nothing touched
        assert inboxes[f"{side}_hand/tactile"].last.header.frame_id == f"{side}_hand_base"
        assert inboxes[f"{side}_arm/ee_pose"].last.header.frame_id == "base_link"
    for name, cam in CAMERAS.items():
        image, info = inboxes[f"{name}/image"].last, inboxes[f"{name}/info"].last
        assert decode_image(image).shape == (48, 64, 3) and (info.width, info.height) == (64, 48)
        assert image.header.stamp == info.header.stamp and image.header.frame_id == cam.frame_id
        k = intrinsics(info)
        assert k[0, 2] == pytest.approx(31.5) and k[1, 2] == pytest.approx(23.5)
        assert decode_image(image).std() > 5          # a rendered scene, not a blank buffer
    status = decode_episode_status(inboxes["episode/status"].last)
    assert status.task == "earbud_flipping" and status.subtasks == ("grasp", "rotate", "release")


def wait_joint(ros, inbox, name, predicate, what, timeout=30.0):
    ros.wait_until(lambda: inbox.last is not None and predicate(
        decode_joint_state(inbox.last, [name])[0]), timeout, what)


def test_hand_joint_command_moves_actuated_and_coupled_joints(ros, start_sim):
    joints = subscribe(ros, "joint_states")
    command = command_publisher(ros, "right_hand/joint_command")
    start_sim(realtime=False)
    names = hand_joint_names("right")
    targets = np.array([0.5, 0.2, 0.6, 0.1, -0.1, 0.2, 1.0, 0.9, 0.8, 0.7])
    ros.wait_for_subscribers(command)
    command.publish(encode_joint_state(names, targets))
    wait_joint(ros, joints, "right_index_mcp", lambda q: abs(q - 1.0) < 0.02, "index mcp at 1.0")
    time.sleep(0.5)
    msg = joints.last
    np.testing.assert_allclose(decode_joint_state(msg, names), targets, atol=0.03)
    coupled = decode_joint_state(msg, ["right_index_pip", "right_middle_pip", "right_thumb_ip",
                                       "right_little_metacarpal"])
    np.testing.assert_allclose(coupled, [1.1 * 1.0, 1.1 * 0.9, 1.1 * 0.6, 0.25 * 0.7], atol=0.04)
    assert abs(decode_joint_state(msg, ["left_index_mcp"])[0]) < 0.01


def test_ee_command_moves_the_hand_to_a_reachable_target(ros, start_sim):
    poses = subscribe(ros, "left_arm/ee_pose")
    command = command_publisher(ros, "left_arm/ee_command")
    start_sim(realtime=False)
    poses.wait_for(1, timeout=30.0)
    target = decode_pose(poses.last)
    target[:3] += [0.05, 0.04, -0.08]
    ros.wait_for_subscribers(command)
    command.publish(encode_pose(target, frame_id="base_link"))
    ros.wait_until(lambda: np.linalg.norm(decode_pose(poses.last)[:3] - target[:3]) < 0.005,
                   timeout=60.0, what="left hand within 5 mm of its target")
    reached = decode_pose(poses.last)
    angle = 2 * math.acos(min(1.0, abs(float(np.dot(reached[3:], target[3:])))))
    assert angle < 0.02


def warnings_about(log, text):
    return [m.msg for m in log.messages if m.level == Log.WARN and text in m.msg]


def test_bad_commands_are_rejected_or_clamped_and_the_last_valid_command_holds(ros, start_sim):
    log = ros.subscribe("/rosout", Log, 100)
    joints = subscribe(ros, "joint_states")
    poses = subscribe(ros, "right_arm/ee_pose")
    hand = command_publisher(ros, "right_hand/joint_command")
    arm = command_publisher(ros, "right_arm/ee_command")
    base = command_publisher(ros, "cmd_vel")
    node = start_sim(realtime=False)
    for pub in (hand, arm, base):
        ros.wait_for_subscribers(pub)
    poses.wait_for(1, timeout=30.0)
    home = decode_pose(poses.last)

    hand.publish(encode_joint_state(["right_index_mcp"], [0.8]))            # valid
    wait_joint(ros, joints, "right_index_mcp", lambda q: abs(q - 0.8) < 0.02, "index at 0.8")
    nan = JointState(name=["right_index_mcp"], position=[float("nan")])
    hand.publish(nan)
    hand.publish(JointState(name=["right_index_mcp", "right_ring_mcp"], position=[0.1]))
    hand.publish(encode_joint_state(["left_index_mcp", "right_wrist"], [0.2, 0.2]))
    hand.publish(encode_joint_state(["right_thumb_mcp"], [7.0]))            # clamped to 1.2
    bad_pose = PoseStamped()
    bad_pose.header.frame_id = "base_link"
    bad_pose.pose.position.x = float("nan")
    arm.publish(bad_pose)                                                   # NaN
    zero_quat = encode_pose(home, frame_id="base_link")
    zero_quat.pose.orientation.w = 0.0
    zero_quat.pose.orientation.x = zero_quat.pose.orientation.y = zero_quat.pose.orientation.z = 0.0
    arm.publish(zero_quat)                                                  # no orientation
    arm.publish(encode_pose(home + [0.1, 0, 0, 0, 0, 0, 0], frame_id="map"))  # unknown frame
    far = home.copy()
    far[:3] = [3.0, -2.0, 2.0]
    arm.publish(encode_pose(far, frame_id="base_link"))                     # out of reach
    twist = Twist()
    twist.linear.x = float("inf")
    base.publish(twist)
    for text in ("right_hand/joint_command rejected", "ignored unknown joints",
                 "clamped ['right_thumb_mcp']", "right_arm/ee_command rejected",
                 "right_arm/ee_command out of reach", "cmd_vel rejected"):
        ros.wait_until(lambda: warnings_about(log, text), timeout=30.0, what=f"a warning: {text}")
    # Logs are throttled per kind; every bad message is counted: NaN, mismatched lengths,
    # only unknown names (hand); NaN, zero quaternion, wrong frame (arm); inf (base).
    ros.wait_until(lambda: node.rejected == {"right_hand/joint_command": 3,
                                             "right_arm/ee_command": 3, "cmd_vel": 1},
                   timeout=30.0, what="3 + 3 + 1 rejected commands")
    wait_joint(ros, joints, "right_thumb_mcp", lambda q: abs(q - 1.2) < 0.03, "thumb clamped at 1.2")
    joints.clear()
    joints.wait_for(50, timeout=30.0)                       # still publishing
    q = decode_joint_state(joints.last, ["right_index_mcp", "right_ring_mcp", "left_index_mcp"])
    np.testing.assert_allclose(q, [0.8, 0.0, 0.0], atol=0.03)   # the last valid command held
    # The unreachable target was approached as far as the arm reaches, never through NaN.
    ros.wait_until(lambda: np.linalg.norm(decode_pose(poses.last)[:3] - home[:3]) > 0.1,
                   timeout=30.0, what="the arm reaching toward the far target")
    assert np.all(np.isfinite(decode_pose(poses.last)))


def test_reset_service_loads_the_task_and_seed_parameters(ros, start_sim):
    status_inbox = subscribe(ros, "episode/status")
    instruction = subscribe(ros, "instruction")
    images = subscribe(ros, "head_camera/image")
    start_sim(realtime=False)
    spec = contract.SERVICES["sim/reset"]
    client = ros.probe.create_client(contract.service_class(spec.srv_type), spec.name)
    params = AsyncParameterClient(ros.probe, contract.SIM_NODE_NAME)
    assert client.wait_for_service(timeout_sec=30.0) and params.wait_for_services(timeout_sec=30.0)

    def call_reset():
        future = client.call_async(contract.service_class(spec.srv_type).Request())
        ros.wait_until(future.done, timeout=60.0, what="the reset service's answer")
        return future.result()

    def set_params(**values):
        future = params.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        ros.wait_until(future.done, timeout=30.0, what="set_parameters")
        assert all(r.successful for r in future.result().results)

    set_params(task="postcard_retrieval", seed=4)
    answer = call_reset()
    assert answer.success, answer.message
    ros.wait_until(lambda: status_inbox.last is not None
                   and decode_episode_status(status_inbox.last).task == "postcard_retrieval",
                   timeout=30.0, what="status of the new task")
    status = decode_episode_status(status_inbox.last)
    assert status.seed == 4 and status.subtasks == ("slide", "grasp", "place")
    assert not any(status.completed)
    ros.wait_until(lambda: "postcard" in (instruction.last.data if instruction.last else ""),
                   timeout=30.0, what="the new instruction")
    images.clear()
    images.wait_for(3, timeout=30.0)                         # cameras render the new scene
    set_params(task="no_such_task")
    answer = call_reset()
    assert not answer.success and "known tasks" in answer.message
    assert decode_episode_status(status_inbox.last).task == "postcard_retrieval"
