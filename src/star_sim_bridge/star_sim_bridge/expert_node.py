"""``ros2 run star_sim_bridge expert`` (venv: ``star-expert``): the scripted expert as a node.

Watches the sim's episode status; when a new episode starts (``/sim/reset``) it waits for the
robot's state measured after the reset, plans the episode (:mod:`star_sim_bridge.expert`, task
and seed from the status) and publishes both arms' ``ee_command`` and both hands'
``joint_command`` at ``rate_hz`` in node time (use ``use_sim_time:=true`` with the sim), holds
the final targets for ``hold_s`` and goes quiet until the next episode. A task without a plan
is refused with one error line. An in-process caller (e.g. ``star-collect``) follows it through
``playing`` (the episode start of the plan being played), ``executing`` (a threading event, set
while the plan moves) and ``refused`` (episode start and reason of the last refusal).
"""
from __future__ import annotations

import threading

from rclpy.node import Node

from star_msgs_py import contract
from star_msgs_py.contract import BASE_FRAME, SIDES, hand_joint_names
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.runtime import contract_publisher, node_main, topic_parameter
from star_msgs_py.stamps import stamp_to_ns
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, pack

from .expert import NoExpertError, ScriptedPlan, load_expert_config, plan_episode
from .tasks.spec import load_task

DESCRIPTION = "Scripted expert: plans each sim episode from its task and seed and publishes arm and hand commands."


class ExpertNode(Node):
    """Publishes the scripted expert's commands for every new sim episode."""

    def __init__(self, **node_kwargs):
        super().__init__("star_expert", **node_kwargs)
        self.config = load_expert_config(self.declare_parameter("config_file", "").value or None)
        rate = float(self.declare_parameter("rate_hz", contract.CONTROL_RATE_HZ).value)
        self.hold_s = float(self.declare_parameter("hold_s", 1.0).value)
        self._pub = {key: contract_publisher(self, key) for side in SIDES
                     for key in (f"{side}_arm/ee_command", f"{side}_hand/joint_command")}
        self._latest: dict[str, tuple[int, object]] = {}
        for key in ("joint_states", *(f"{s}_arm/ee_pose" for s in SIDES)):
            spec = contract.topic(key)
            self.create_subscription(contract.message_class(spec.msg_type), topic_parameter(self, key),
                                     lambda msg, k=key: self._remember(k, msg), subscriber_qos(spec))
        status = contract.topic("episode/status")
        self.create_subscription(contract.message_class(status.msg_type),
                                 topic_parameter(self, "episode/status"), self._on_status,
                                 subscriber_qos(status))
        self._lock = threading.Lock()
        self._episode: EpisodeStatus | None = None   # the episode being (or waiting to be) played
        self._planned_start: int | None = None
        self._plan: ScriptedPlan | None = None
        self._plan_start_ns = 0
        self.playing: int | None = None
        self.refused: tuple[int, str] | None = None
        self.executing = threading.Event()
        self.create_timer(1.0 / rate, self._tick)

    def _remember(self, key: str, msg) -> None:
        with self._lock:
            self._latest[key] = (stamp_to_ns(msg.header.stamp), msg)

    def _on_status(self, msg) -> None:
        try:
            status = decode_episode_status(msg)
        except ContractError as exc:
            self.get_logger().warning(f"bad episode status ignored: {exc}", throttle_duration_sec=2.0)
            return
        with self._lock:
            if status.episode_start_ns != self._planned_start:
                self._episode, self._planned_start, self._plan = status, status.episode_start_ns, None
                self.playing = None
                self.executing.clear()

    def _start_state(self, after_ns: int):
        """The state measured at or after ``after_ns``, or None while it has not arrived."""
        needed = ("joint_states", "left_arm/ee_pose", "right_arm/ee_pose")
        if any(k not in self._latest or self._latest[k][0] < after_ns for k in needed):
            return None
        joints = self._latest["joint_states"][1]
        return pack(RobotVector(decode_pose(self._latest["left_arm/ee_pose"][1]),
                                decode_pose(self._latest["right_arm/ee_pose"][1]),
                                *(decode_joint_state(joints, hand_joint_names(s)) for s in SIDES)))

    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        with self._lock:
            episode = self._episode
            if episode is not None and self._plan is None:
                start = self._start_state(episode.episode_start_ns)
                if start is None:
                    return
                self._episode = None
                try:
                    self._plan = plan_episode(load_task(episode.task), episode.seed, start,
                                              self.config)
                except (NoExpertError, ValueError) as exc:
                    self.get_logger().error(f"expert: {exc}")
                    self.refused = (episode.episode_start_ns, str(exc))
                    return
                self._plan_start_ns = now
                self.playing = episode.episode_start_ns
                self.executing.set()
                self.get_logger().info(f"playing {episode.task} seed {episode.seed}: "
                                       f"{self._plan.duration_s:.1f} s")
            plan, t = self._plan, (now - self._plan_start_ns) / 1e9
        if plan is None:
            return
        if t >= plan.duration_s:
            self.executing.clear()
        if t >= plan.duration_s + self.hold_s:
            with self._lock:
                if self._plan is plan:
                    self._plan, self.playing = None, None
            return
        self._publish(plan.action(t), now)

    def _publish(self, action, stamp_ns: int) -> None:
        for side in SIDES:
            self._pub[f"{side}_arm/ee_command"].publish(
                encode_pose(action[EE_SLICES[side]], stamp_ns=stamp_ns, frame_id=BASE_FRAME))
            self._pub[f"{side}_hand/joint_command"].publish(
                encode_joint_state(hand_joint_names(side), action[HAND_SLICES[side]],
                                   stamp_ns=stamp_ns))


def main(argv: list[str] | None = None) -> int:
    return node_main("star_sim_bridge expert", DESCRIPTION, lambda: [ExpertNode()], argv)


if __name__ == "__main__":
    raise SystemExit(main())
