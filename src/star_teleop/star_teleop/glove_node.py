"""``ros2 run star_teleop glove`` (venv: ``star-glove``): glove + tracker teleoperation.

Subscribes to the skeleton gloves' encoder angles, the wrist trackers, the end-effector poses
and the paddle; publishes ``/<side>_hand/joint_command`` and ``/<side>_arm/ee_command`` at the
glove rate. Each hand is retargeted on its own worker thread (the executor thread only decodes
messages), so a slow solve never stalls the other hand or the callbacks; a worker that falls
behind skips to the newest glove frame. Glove silence beyond ``glove_timeout_s`` holds the last
commands and warns; malformed or NaN messages are rejected with a throttled warning. When the
node clock jumps back (``use_sim_time`` and a restarted sim) each arm clutch lets go and the
end-effector pose is forgotten, so an engaged arm re-anchors on the restarted robot's pose
instead of commanding the old offset; one log line says so (the glove and tracker watchdogs
run on the monotonic clock and need nothing).
"""
from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Joy, JointState

from star_msgs_py.clock_jumps import ClockJump, watch_clock_jumps
from star_msgs_py.contract import BASE_FRAME, SERVICES, SIDES, hand_joint_names, service_class, topic
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.runtime import contract_publisher, node_main, service_parameter, topic_parameter
from star_msgs_py.stamps import stamp_to_ns

from .arm_teleop import ArmClutch
from .glove.model import GloveKinematics
from .paddle import EPISODE_ACTIONS, Paddle
from .retarget.hand_kinematics import HandKinematics
from .retarget.solver import Retargeter
from .teleop_config import TeleopConfig, load_teleop_config

DESCRIPTION = ("Glove + tracker teleoperation node: retargets both hands and publishes hand "
               "joint commands and arm end-effector commands.")
WARN_PERIOD_S = 2.0
_EPISODE_SERVICE = {"start_episode": "recorder/start", "stop_episode": "recorder/stop",
                    "discard_episode": "recorder/discard"}


@dataclass
class SideStats:
    """Counters of one side, readable while the node runs."""

    glove_frames: int = 0
    rejected: int = 0
    skipped: int = 0                 # frames superseded before their solve started
    solved: int = 0
    hand_commands: int = 0
    arm_commands: int = 0
    held: int = 0                    # commands republished while holding
    jumped_fingertips: int = 0       # frames whose jumping fingertips the retargeter held or slowed
    solve_times_s: deque = field(default_factory=lambda: deque(maxlen=2000))


class _LatestFrame:
    """A one-slot mailbox: the worker always takes the newest glove frame."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item = None
        self.closed = False

    def put(self, item) -> bool:
        """Store ``item``; True if it replaced one the worker had not taken yet."""
        with self._cond:
            replaced = self._item is not None
            self._item = item
            self._cond.notify()
            return replaced

    def take(self):
        with self._cond:
            while self._item is None and not self.closed:
                self._cond.wait(0.5)
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()


class _Side:
    """Everything of one side: its models, its clutch, its latest inputs and publishers."""

    def __init__(self, node: "GloveTeleopNode", side: str, config: TeleopConfig):
        self.side = side
        self.glove = GloveKinematics(side, config.glove)
        self.retargeter = Retargeter(HandKinematics(side), config.retarget)
        self.clutch = ArmClutch(config.arm)
        self.joint_names = hand_joint_names(side)
        self.stats = SideStats()
        self.lock = threading.Lock()            # guards the fields below and publishing
        self.last_glove_time: float | None = None   # monotonic receive time
        self.tracker: tuple[np.ndarray, float] | None = None    # pose, monotonic receive time
        self.ee_pose: tuple[np.ndarray, float] | None = None
        self.hand_command: np.ndarray | None = None
        self.frames = _LatestFrame()
        self.ee_pose_topic = node.topic_name(f"{side}_arm/ee_pose")
        self.hand_pub = contract_publisher(node, f"{side}_hand/joint_command")
        self.arm_pub = contract_publisher(node, f"{side}_arm/ee_command")
        self.worker = threading.Thread(target=node._work, args=(self,), daemon=True,
                                       name=f"star-retarget-{side}")


class GloveTeleopNode(Node):
    """Thin shell around the teleoperation core (glove FK, retargeting, clutch, paddle)."""

    def __init__(self, *, config: TeleopConfig | None = None, node_name: str = "star_glove_teleop",
                 **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        self.declare_parameter("config_file", "")
        self.declare_parameter("sides", list(SIDES))
        path = self.get_parameter("config_file").value
        self.config = config or load_teleop_config(path or None)
        sides = list(self.get_parameter("sides").value)
        if not sides or set(sides) - set(SIDES):
            Node.destroy_node(self)
            raise ValueError(f"parameter sides must be a non-empty subset of {SIDES}, got {sides}")
        self.paddle = Paddle(self.config.paddle)
        self._paddle_lock = threading.Lock()
        # Explicit engagement (star-replay, star-ops, `ros2 param set`): true engages, false
        # disengages, whatever the state; the paddle's engage button toggles and updates it.
        self.paddle.set_engaged(self.declare_parameter("engaged", False).value)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.sides = {s: _Side(self, s, self.config) for s in sides}
        inputs = MutuallyExclusiveCallbackGroup()
        for side, state in self.sides.items():
            self.create_subscription(JointState, self.topic_name(f"glove/{side}"),
                                     lambda m, s=state: self._on_glove(s, m),
                                     subscriber_qos(topic(f"glove/{side}")), callback_group=inputs)
            self.create_subscription(PoseStamped, self.topic_name(f"tracker/{side}"),
                                     lambda m, s=state: self._on_tracker(s, m),
                                     subscriber_qos(topic(f"tracker/{side}")), callback_group=inputs)
            self.create_subscription(PoseStamped, state.ee_pose_topic,
                                     lambda m, s=state: self._on_ee_pose(s, m),
                                     subscriber_qos(topic(f"{side}_arm/ee_pose")), callback_group=inputs)
        self.create_subscription(Joy, self.topic_name("paddle"), self._on_paddle,
                                 subscriber_qos(topic("paddle")), callback_group=inputs)
        self.episode_clients = {}
        for action, key in _EPISODE_SERVICE.items():
            spec = SERVICES[key]
            name = service_parameter(self, key)
            self.episode_clients[action] = self.create_client(service_class(spec.srv_type), name)
        self.create_timer(1.0 / self.config.node.hold_rate_hz, self._watchdog,
                          callback_group=MutuallyExclusiveCallbackGroup())
        self._running = True
        self._clock_jumps = watch_clock_jumps(self, self._on_clock_jump)
        for state in self.sides.values():
            state.worker.start()
        self.get_logger().info(f"glove teleoperation for {sides}; press paddle button "
                               f"{self.config.paddle.buttons['engage']} to engage")

    def topic_name(self, key: str) -> str:
        """The topic of contract key ``key`` (remappable by parameter ``topics.<key>``)."""
        return topic_parameter(self, key)

    @property
    def engaged(self) -> bool:
        with self._paddle_lock:
            return self.paddle.engaged

    def stats(self, side: str) -> SideStats:
        return self.sides[side].stats

    # -- callbacks (executor thread): decode and hand over ---------------------------------------
    def _on_glove(self, state: _Side, msg: JointState) -> None:
        try:
            angles = decode_joint_state(msg, state.glove.joint_names)
        except ValueError as exc:
            state.stats.rejected += 1
            self.get_logger().warning(f"{state.side} glove message rejected: {exc}",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        state.stats.glove_frames += 1
        with state.lock:
            state.last_glove_time = time.monotonic()
        if state.frames.put((angles, stamp_to_ns(msg.header.stamp))):
            state.stats.skipped += 1

    def _on_tracker(self, state: _Side, msg: PoseStamped) -> None:
        try:
            pose = decode_pose(msg)
        except ValueError as exc:
            self.get_logger().warning(f"{state.side} tracker pose rejected: {exc}",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        with state.lock:
            state.tracker = (pose, time.monotonic())

    def _on_ee_pose(self, state: _Side, msg: PoseStamped) -> None:
        try:
            pose = decode_pose(msg)
        except ValueError as exc:
            self.get_logger().warning(f"{state.side} end-effector pose rejected: {exc}",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        if msg.header.frame_id and msg.header.frame_id != BASE_FRAME:
            self.get_logger().warning(f"{state.side} ee_pose is in frame {msg.header.frame_id!r}, "
                                      f"expected {BASE_FRAME!r}; ignored",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        with state.lock:
            state.ee_pose = (pose, time.monotonic())

    def _on_paddle(self, msg: Joy) -> None:
        try:
            with self._paddle_lock:
                events = self.paddle.update(list(msg.buttons))
        except ValueError as exc:
            self.get_logger().warning(f"paddle message rejected: {exc}",
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        for event in events:
            if event in EPISODE_ACTIONS:
                self._call_recorder(event)
            else:
                self.get_logger().info(f"paddle: {event}")
            if event in ("engage", "disengage"):      # the parameter tells the state
                self.set_parameters([Parameter("engaged", value=event == "engage")])

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name != "engaged":
                continue
            if param.type_ != Parameter.Type.BOOL:
                return SetParametersResult(successful=False, reason="engaged must be a bool")
            with self._paddle_lock:
                event = self.paddle.set_engaged(param.value)
            if event is not None:
                self.get_logger().info(f"parameter engaged: {event}")
        return SetParametersResult(successful=True)

    def _call_recorder(self, action: str) -> None:
        client = self.episode_clients[action]
        if not client.service_is_ready():
            self.get_logger().error(f"paddle {action}: recorder service {client.srv_name} is not "
                                    "available (is `star-record` running?); nothing was done")
            return
        future = client.call_async(client.srv_type.Request())
        future.add_done_callback(lambda f, a=action: self._recorder_answered(a, f))

    def _recorder_answered(self, action: str, future) -> None:
        response = None if future.exception() is not None else future.result()
        if response is None or not response.success:
            why = response.message if response is not None else f"call failed: {future.exception()}"
            self.get_logger().error(f"paddle {action}: recorder refused: {why}")
        else:
            self.get_logger().info(f"paddle {action}: {response.message or 'ok'}")

    def _on_clock_jump(self, jump: ClockJump) -> str:
        """The robot may have restarted: re-anchor the arms on their next fresh pose."""
        for state in self.sides.values():
            with state.lock:
                state.clutch = ArmClutch(self.config.arm)
                state.ee_pose = None
        return "arm clutches released; an active arm re-engages at its next end-effector pose"

    # -- worker (one thread per side): retarget and publish --------------------------------------
    def _work(self, state: _Side) -> None:
        while self._running:
            frame = state.frames.take()
            if frame is None:
                continue
            angles, stamp_ns = frame
            try:
                positions, rotations = state.glove.fingertips(angles)
                q = state.retargeter.retarget(positions, rotations)
            except ValueError as exc:          # e.g. a glove model that yields NaN
                state.stats.rejected += 1
                self.get_logger().warning(f"{state.side} retargeting failed: {exc}",
                                          throttle_duration_sec=WARN_PERIOD_S)
                continue
            except Exception as exc:           # a solver bug must not end this side's worker
                state.stats.rejected += 1
                self.get_logger().error(f"{state.side} retargeting failed: "
                                        f"{type(exc).__name__}: {exc}",
                                        throttle_duration_sec=WARN_PERIOD_S)
                continue
            state.stats.solved += 1
            report = state.retargeter.report
            state.stats.solve_times_s.append(report.solve_time_s)
            if report.jumped:
                state.stats.jumped_fingertips += 1
                self.get_logger().warning(
                    f"{state.side}: fingertips {list(report.jumped)} jumped up to "
                    f"{1e3 * report.largest_jump_m:.0f} mm in a frame (tracking glitch?): held or "
                    "slowed to retarget.glitches.max_jump_m per frame",
                    throttle_duration_sec=WARN_PERIOD_S)
            stamp_ns = stamp_ns or self.get_clock().now().nanoseconds
            with state.lock:
                if self.engaged or not self.config.node.hands_require_engage:
                    state.hand_command = q
                self._publish(state, stamp_ns, held=False)

    def _watchdog(self) -> None:
        """Republish the held commands of sides whose glove went silent, and say so."""
        now = time.monotonic()
        timeout = self.config.node.glove_timeout_s
        for state in self.sides.values():
            with state.lock:
                last = state.last_glove_time
                if last is not None and now - last <= timeout:
                    continue
                silent = "no glove message yet" if last is None else \
                    f"glove silent for {1e3 * (now - last):.0f} ms"
                if state.hand_command is not None or state.clutch.command is not None:
                    self.get_logger().warning(f"{state.side}: {silent}; holding the last commands",
                                              throttle_duration_sec=WARN_PERIOD_S)
                    self._publish(state, self.get_clock().now().nanoseconds, held=True)

    def _publish(self, state: _Side, stamp_ns: int, held: bool) -> None:
        """Publish the hand command and the arm command of ``state`` (its lock held)."""
        node_cfg = self.config.node
        now = time.monotonic()
        if held:
            arm_command = state.clutch.update(False, None, None)
        else:
            with self._paddle_lock:
                active = self.paddle.arms_active
            tracker = None
            if state.tracker is not None and now - state.tracker[1] <= node_cfg.tracker_timeout_s:
                tracker = state.tracker[0]
            elif active:
                self.get_logger().warning(f"{state.side} tracker silent: holding the arm",
                                          throttle_duration_sec=WARN_PERIOD_S)
            ee = None
            if state.ee_pose is not None and now - state.ee_pose[1] <= node_cfg.ee_pose_max_age_s:
                ee = state.ee_pose[0]
            elif active and not state.clutch.engaged:
                self.get_logger().warning(f"{state.side} arm cannot engage: no fresh end-effector "
                                          f"pose on {state.ee_pose_topic}",
                                          throttle_duration_sec=WARN_PERIOD_S)
            arm_command = state.clutch.update(active, tracker, ee)
        if state.hand_command is not None:
            state.hand_pub.publish(encode_joint_state(state.joint_names, state.hand_command,
                                                      stamp_ns=stamp_ns))
            state.stats.hand_commands += 1
            state.stats.held += held
        if arm_command is not None:
            state.arm_pub.publish(encode_pose(arm_command, stamp_ns=stamp_ns, frame_id=BASE_FRAME))
            state.stats.arm_commands += 1

    def destroy_node(self) -> None:
        self._running = False
        for state in self.sides.values():
            state.frames.close()
        for state in self.sides.values():
            if state.worker.is_alive():
                state.worker.join(timeout=2.0)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main("star_teleop glove", DESCRIPTION, lambda: [GloveTeleopNode()], argv,
                     params="glove")


if __name__ == "__main__":
    raise SystemExit(main())
