"""``ros2 run star_sim_bridge sim`` (venv: ``star-sim``): the MuJoCo STAR robot publishing every
contract topic the real robot publishes, and obeying the same commands.

Thin shell around :class:`~star_sim_bridge.runner.SimRunner`: parameters, message conversion
with star_msgs_py codecs and QoS, and clear throttled warnings for bad commands (the last
valid command holds). Parameters: ``config_file`` (default config/sim.yaml) and, overriding
it, ``task``, ``seed``, ``realtime``, ``render_width``/``render_height`` (0: native),
``tactile_noise``, ``lockstep.enabled`` / ``lockstep.timeout_s`` (the sim waits for the policy
node's permits; its sensor topics are then reliable, so no sample the policy waits for is
lost), ``disturbance.enabled`` / ``disturbance.seed`` (tracking disturbances for
demonstrations, :mod:`~star_sim_bridge.disturbance`); ``topics.<contract key with dots>`` renames a topic. The ``task`` and ``seed``
parameters take effect on the next call of the reset service, which answers a burst of up to
``services.queue_depth`` simultaneous calls (default 100), one after the other.
"""
from __future__ import annotations

from collections import Counter

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from star_msgs_py import contract
from star_msgs_py.contract import BASE_FRAME, CAMERAS, SIDES, SIM_NODE_NAME, hand_frame
from star_msgs_py.episode_codec import EpisodeStatus, encode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.image_codec import camera_info, encode_image
from star_msgs_py.joint_codec import decode_named_positions, encode_joint_state
from star_msgs_py.lockstep_codec import SimHold, decode_permit, encode_hold
from star_msgs_py.pose_codec import decode_pose, decode_twist, encode_pose, encode_pose_array
from star_msgs_py.qos import qos_for, reliable
from star_msgs_py.runtime import contract_publisher, node_main, topic_parameter
from star_msgs_py.services import contract_service
from star_msgs_py.stamps import ns_to_stamp, stamp_to_ns
from star_msgs_py.tactile_codec import encode_tactile

from .config import SimConfig
from .rendering import Intrinsics
from .runner import SimRunner
from .tasks.spec import TaskSpecError

DESCRIPTION = "MuJoCo simulation of the STAR robot publishing every contract topic."
_THROTTLE_S = 2.0


class SimNode(Node):
    """ROS interface of the simulated robot."""

    def __init__(self, **node_kwargs):
        super().__init__(SIM_NODE_NAME, **node_kwargs)
        path = self.declare_parameter("config_file", "").value or None
        defaults = SimConfig.load(path)
        task = self.declare_parameter("task", defaults.task).value
        seed = self.declare_parameter("seed", defaults.seed).value
        realtime = self.declare_parameter("realtime", defaults.realtime).value
        width = self.declare_parameter("render_width", defaults.render.width or 0).value
        height = self.declare_parameter("render_height", defaults.render.height or 0).value
        noise = self.declare_parameter("tactile_noise", defaults.tactile_noise).value
        lockstep = self.declare_parameter("lockstep.enabled", defaults.lockstep).value
        lockstep_timeout = self.declare_parameter("lockstep.timeout_s",
                                                  defaults.lockstep_timeout_s).value
        disturbance = {"enabled": self.declare_parameter(
                           "disturbance.enabled", defaults.disturbance.enabled).value,
                       "seed": self.declare_parameter(
                           "disturbance.seed", defaults.disturbance.seed).value}
        config = SimConfig.load(path, task=task, seed=seed, realtime=realtime,
                                tactile_noise=noise, lockstep=lockstep,
                                lockstep_timeout_s=lockstep_timeout, disturbance=disturbance,
                                render={"width": width or None, "height": height or None})
        keys = ("clock", "joint_states", "instruction", "episode/status", "sim/objects",
                *(f"{s}_arm/ee_pose" for s in SIDES), *(f"{s}_hand/tactile" for s in SIDES),
                *(f"{c}/image" for c in CAMERAS), *(f"{c}/info" for c in CAMERAS))
        self._pub = {key: contract_publisher(self, key, reliable(qos_for(contract.topic(key)))
                                             if lockstep and contract.topic(key).qos == "sensor"
                                             else None) for key in keys}
        if lockstep:
            self._pub["lockstep/hold"] = contract_publisher(self, "lockstep/hold")
            self._subscribe("lockstep/permit", self._on_permit)
        for side in SIDES:
            self._subscribe(f"{side}_arm/ee_command", lambda msg, s=side: self._on_ee_command(s, msg))
            self._subscribe(f"{side}_hand/joint_command",
                            lambda msg, s=side: self._on_joint_command(s, msg))
        self._subscribe("cmd_vel", self._on_cmd_vel)
        contract_service(self, "sim/reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.rejected: Counter[str] = Counter()   # commands rejected per topic (logs throttle)
        self.published: Counter[str] = Counter()  # messages sent per contract topic key
        self.runner = SimRunner(config, self).start()
        self.get_logger().info(
            f"simulating task {config.task!r} seed {config.seed}, realtime={config.realtime}, "
            f"{'lockstep, ' if config.lockstep else ''}"
            f"{'tracking disturbances on, ' if config.disturbance.enabled else ''}"
            f"cameras at {'native size' if not width else f'{width}x{height}'}")

    def _topic_name(self, key: str) -> str:
        return topic_parameter(self, key)

    def _subscribe(self, key: str, callback) -> None:
        spec = contract.topic(key)
        if spec.qos == "command" and spec.msg_type != "geometry_msgs/msg/Twist":
            def handle(msg, inner=callback):     # lockstep: the stamp has arrived (and applied)
                gate = self.runner.lockstep
                if gate is not None and stamp_to_ns(msg.header.stamp) < gate.epoch_ns:
                    self.rejected[f"{key} (earlier episode)"] += 1
                    return      # sent for the episode before the reset: would land at random
                inner(msg)
                if gate is not None:
                    gate.command_arrived(key, stamp_to_ns(msg.header.stamp))
            callback = handle
        self.create_subscription(contract.message_class(spec.msg_type), self._topic_name(key),
                                 callback, qos_for(spec))

    def _on_permit(self, msg) -> None:
        try:
            permit = decode_permit(msg)
        except ContractError as exc:
            self.rejected["lockstep/permit"] += 1
            self.get_logger().warning(f"lockstep permit rejected: {exc}",
                                      throttle_duration_sec=_THROTTLE_S)
            return
        self.runner.lockstep.offer(permit)

    # -- commands ------------------------------------------------------------------------------
    def _on_ee_command(self, side: str, msg) -> None:
        try:
            pose = decode_pose(msg)
        except ContractError as exc:
            self.rejected[f"{side}_arm/ee_command"] += 1
            self.get_logger().warning(f"{side}_arm/ee_command rejected, last target holds: {exc}",
                                      throttle_duration_sec=_THROTTLE_S)
            return
        if msg.header.frame_id not in ("", BASE_FRAME):
            self.rejected[f"{side}_arm/ee_command"] += 1
            self.get_logger().warning(
                f"{side}_arm/ee_command rejected, last target holds: frame_id "
                f"{msg.header.frame_id!r} is not {BASE_FRAME!r}", throttle_duration_sec=_THROTTLE_S)
            return
        result = self.runner.command(lambda sim: sim.command_ee(side, pose))
        if result.out_of_reach:
            self.get_logger().warning(
                f"{side}_arm/ee_command out of reach: moving to the closest pose the arm's joint "
                f"limits allow, {result.position_error * 1000:.1f} mm and "
                f"{np.degrees(result.orientation_error):.1f} deg from the target",
                throttle_duration_sec=_THROTTLE_S)

    def _on_joint_command(self, side: str, msg) -> None:
        try:
            names, positions = decode_named_positions(msg)
        except ContractError as exc:
            self.rejected[f"{side}_hand/joint_command"] += 1
            self.get_logger().warning(f"{side}_hand/joint_command rejected, last command holds: "
                                      f"{exc}", throttle_duration_sec=_THROTTLE_S)
            return
        report = self.runner.command(lambda sim: sim.command_hand(side, names, positions))
        if not report.applied:
            self.rejected[f"{side}_hand/joint_command"] += 1
        if report.unknown:
            self.get_logger().warning(
                f"{side}_hand/joint_command: ignored unknown joints {report.unknown} "
                f"(expected {contract.hand_joint_names(side)})", throttle_duration_sec=_THROTTLE_S)
        if report.clamped:
            self.get_logger().warning(f"{side}_hand/joint_command: clamped {report.clamped} to "
                                      f"their joint limits", throttle_duration_sec=_THROTTLE_S)

    def _on_cmd_vel(self, msg) -> None:
        try:
            twist = decode_twist(msg)
        except ContractError as exc:
            self.rejected["cmd_vel"] += 1
            self.get_logger().warning(f"cmd_vel rejected, base keeps its last command: {exc}",
                                      throttle_duration_sec=_THROTTLE_S)
            return
        if self.runner.command(lambda sim: sim.command_base(twist)):
            self.get_logger().warning("cmd_vel above the base's speed limits: limited",
                                      throttle_duration_sec=_THROTTLE_S)

    def _on_reset(self, request, response):
        task = self.get_parameter("task").value
        seed = self.get_parameter("seed").value
        try:
            self.runner.reset(task, int(seed))
        except (TaskSpecError, ValueError) as exc:
            response.success, response.message = False, f"reset failed, episode unchanged: {exc}"
            return response
        except Exception as exc:   # e.g. the loop timed out: answer, and keep the node serving
            response.success = False
            response.message = f"reset failed: {type(exc).__name__}: {exc}"
            self.get_logger().error(response.message)
            return response
        response.success, response.message = True, f"reset to task {task!r} seed {seed}"
        self.get_logger().info(response.message)
        return response

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "realtime" and param.type_ == Parameter.Type.BOOL:
                self.runner.realtime = param.value
        return SetParametersResult(successful=True)

    # -- outputs (runner.Outputs) ----------------------------------------------------------------
    def _send(self, key: str, msg) -> None:
        try:
            self._pub[key].publish(msg)
        except Exception:
            if self.context.ok():
                raise
            return            # Ctrl-C shut the context down under the sim threads: drop quietly
        self.published[key] += 1

    def clock(self, stamp_ns: int) -> None:
        self._send("clock", Clock(clock=ns_to_stamp(stamp_ns)))

    def joint_states(self, stamp_ns: int, names: list[str], positions: np.ndarray,
                     velocities: np.ndarray) -> None:
        self._send("joint_states", encode_joint_state(names, positions, velocities, stamp_ns=stamp_ns))

    def ee_poses(self, stamp_ns: int, poses: dict[str, np.ndarray]) -> None:
        for side, pose in poses.items():
            self._send(f"{side}_arm/ee_pose", encode_pose(pose, stamp_ns=stamp_ns, frame_id=BASE_FRAME))

    def object_poses(self, stamp_ns: int, poses: np.ndarray) -> None:
        self._send("sim/objects", encode_pose_array(poses, stamp_ns=stamp_ns, frame_id=BASE_FRAME))

    def tactile(self, stamp_ns: int, readings: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        for side, (forces, positions) in readings.items():
            self._send(f"{side}_hand/tactile", encode_tactile(
                forces, positions, stamp_ns=stamp_ns, frame_id=hand_frame(side)))

    def camera_frames(self, stamp_ns: int, frames: dict[str, np.ndarray],
                      intrinsics: dict[str, Intrinsics]) -> None:
        for name, pixels in frames.items():
            cam, k = CAMERAS[name], intrinsics[name]
            self._send(f"{name}/image", encode_image(pixels, stamp_ns=stamp_ns, frame_id=cam.frame_id))
            self._send(f"{name}/info", camera_info(k.width, k.height, k.fx, k.fy, k.cx, k.cy,
                                                   stamp_ns=stamp_ns, frame_id=cam.frame_id))

    def episode_status(self, status: EpisodeStatus) -> None:
        self._send("episode/status", encode_episode_status(status))

    def instruction(self, text: str) -> None:
        self._send("instruction", String(data=text))

    def lockstep_hold(self, session: int, epoch_ns: int, time_ns: int,
                      stamps: dict[str, int]) -> None:
        keys = {"joint_states": ["joint_states"],
                "ee_pose": [*(f"{s}_arm/ee_pose" for s in SIDES), "sim/objects"],   # same steps
                "tactile": [f"{s}_hand/tactile" for s in SIDES],
                "cameras": [f"{c}/image" for c in CAMERAS]}
        self._send("lockstep/hold", encode_hold(SimHold(session, epoch_ns, time_ns, {
            key: stamp for stream, stamp in stamps.items() for key in keys[stream]})))

    def warning(self, text: str) -> None:
        if self.context.ok():
            self.get_logger().warning(text, throttle_duration_sec=_THROTTLE_S)

    def destroy_node(self) -> None:
        self.runner.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main("star_sim_bridge sim", DESCRIPTION, lambda: [SimNode()], argv,
                     clock_source=True,      # it publishes /clock: never on sim time itself
                     params="sim")


if __name__ == "__main__":
    raise SystemExit(main())
