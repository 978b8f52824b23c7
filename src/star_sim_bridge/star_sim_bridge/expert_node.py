"""``ros2 run star_sim_bridge expert`` (venv: ``star-expert``): the scripted expert as a node.

Watches the sim's episode status; when a new episode starts (``/sim/reset``) it waits for the
robot's state, touch and the objects' ground truth measured after the reset, plans the episode
(:mod:`star_sim_bridge.expert`, task and seed from the status, ``variation_seed`` parameter for
the demonstration's own variation) and publishes both arms' ``ee_command`` and both hands'
``joint_command`` at ``rate_hz`` in node time (use ``use_sim_time:=true`` with the sim), each
tick from the newest observation (touch-regulated grips, retries). When the expert is done it
holds the final targets for ``hold_s`` and goes quiet until the next episode. A task without a
plan is refused with one error line. With ``lockstep.enabled`` (next to a sim in lockstep) it
acts on the episode's 30 Hz tick grid as the sim reaches each tick and permits the sim's next
step (:mod:`star_sim_bridge.expert.lockstep`), so a demonstration does not depend on the CPU. An in-process caller (e.g. ``star-collect``) follows it
through ``playing`` (the episode start being played), ``executing`` (a threading event, set
while the expert acts) and ``refused`` (episode start and reason of the last refusal). When the
node clock jumps back (a restarted sim: its first episode may carry the old one's start stamp)
the episode, its plan and the observations are dropped and the next status plans afresh (one
log line, :mod:`star_msgs_py.clock_jumps`); so too when a status, hold or observation is
stamped before the previous one of its stream, or a new ``/clock`` publisher replaced the old
one ahead of its time (a restart the node did not hear as a jump: it heard the new sim only
after the new sim time had passed the old).
"""
from __future__ import annotations

import threading

from rclpy.node import Node

from star_msgs_py import contract
from star_msgs_py.contract import BASE_FRAME, SIDES, hand_joint_names
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.lockstep_codec import decode_hold, encode_permit
from star_msgs_py.pose_codec import decode_pose, decode_pose_array, encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.runtime import contract_publisher, node_main, topic_parameter
from star_msgs_py.clock_jumps import ClockJump, watch_clock_jumps
from star_msgs_py.stamps import stamp_to_ns
from star_msgs_py.tactile_codec import decode_tactile
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, RobotVector, pack

from .expert import Expert, HandGeometry, NoExpertError, Observation, load_expert_config, plan_episode
from .expert.lockstep import GridTicker
from .tasks.spec import TaskSpec, load_task

DESCRIPTION = "Scripted expert: plans each sim episode from its task and seed and publishes arm and hand commands."
_STATE = ("joint_states", "left_arm/ee_pose", "right_arm/ee_pose", "left_hand/tactile",
          "right_hand/tactile", "sim/objects")
_COMMANDS = tuple(k for side in SIDES for k in (f"{side}_arm/ee_command", f"{side}_hand/joint_command"))


class ExpertNode(Node):
    """Publishes the scripted expert's commands for every new sim episode."""

    def __init__(self, **node_kwargs):
        super().__init__("star_expert", **node_kwargs)
        self.config = load_expert_config(self.declare_parameter("config_dir", "").value or None)
        rate = float(self.declare_parameter("rate_hz", contract.CONTROL_RATE_HZ).value)
        self.hold_s = float(self.declare_parameter("hold_s", 1.0).value)
        self.variation_seed = int(self.declare_parameter("variation_seed", 0).value)
        default_scale = float((self.config.get("variation") or {}).get("scale", 1.0))
        self.variation_scale = float(self.declare_parameter("variation_scale", default_scale).value)
        self.geometry = HandGeometry()
        lockstep = bool(self.declare_parameter("lockstep.enabled", False).value)
        self._pub = {key: contract_publisher(self, key) for key in _COMMANDS}
        self._latest: dict[str, tuple[int, object]] = {}
        for key in (*_STATE, "episode/status", *(("lockstep/hold",) if lockstep else ())):
            spec = contract.topic(key)
            callback = {"episode/status": self._on_status, "lockstep/hold": self._on_hold}.get(
                key, lambda msg, k=key: self._remember(k, msg))
            qos = qos_for(spec) if lockstep else subscriber_qos(spec)   # lockstep: nothing lost
            self.create_subscription(contract.message_class(spec.msg_type), topic_parameter(self, key),
                                     callback, qos)
        self._lock = threading.Lock()
        self._episode: EpisodeStatus | None = None   # the episode being (or waiting to be) played
        self._task: TaskSpec | None = None
        self._planned_start: int | None = None
        self._expert: Expert | None = None
        self._start_ns = 0
        self._done_ns: int | None = None
        self.playing: int | None = None
        self.refused: tuple[int, str] | None = None
        self.executing = threading.Event()
        self._rate = rate
        self.ticker = GridTicker(rate, _STATE, _COMMANDS) if lockstep else None
        if lockstep:
            self._permits = contract_publisher(self, "lockstep/permit")
        else:
            self.create_timer(1.0 / rate, lambda: self._step(self.get_clock().now().nanoseconds))
        self._clock_jumps = watch_clock_jumps(self, self._on_clock_jump)

    def _on_clock_jump(self, jump: ClockJump) -> str:
        """A restarted sim may announce an episode with the old one's start stamp: forget the
        episode, its plan and every observation, so the next status plans afresh."""
        with self._lock:
            self._latest.clear()
            self._episode = self._planned_start = self._expert = self.playing = None
            self._done_ns = None
            self.executing.clear()
            if self.ticker is not None:
                self.ticker = GridTicker(self._rate, _STATE, _COMMANDS)
        return "the episode and its plan dropped; the next episode status plans afresh"

    def _remember(self, key: str, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        self._clock_jumps.stamp(key, stamp)      # stamped before the last: a restarted sim
        with self._lock:
            self._latest[key] = (stamp, msg)
        if self.ticker is not None:
            self._advance()

    def _on_hold(self, msg) -> None:
        try:
            hold = decode_hold(msg)
        except ContractError as exc:
            self.get_logger().warning(f"lockstep hold rejected: {exc}", throttle_duration_sec=2.0)
            return
        self._clock_jumps.stamp("lockstep/hold", hold.time_ns)
        self.ticker.follow(hold)
        self._advance()

    def _advance(self) -> None:
        """Lockstep: act on the due tick, if any, and permit the sim up to the next one."""
        with self._lock:
            received = {k: stamp for k, (stamp, _) in self._latest.items()}
            if self._planned_start != self.ticker.epoch:
                return             # this episode's status has not arrived: do not tick blind
        tick = self.ticker.due(received)
        if tick is not None:
            self._permits.publish(encode_permit(self.ticker.done(self._step(tick))))

    def _on_status(self, msg) -> None:
        try:
            status = decode_episode_status(msg)
        except ContractError as exc:
            self.get_logger().warning(f"bad episode status ignored: {exc}", throttle_duration_sec=2.0)
            return
        self._clock_jumps.stamp("episode/status", status.stamp_ns)
        with self._lock:
            if status.episode_start_ns != self._planned_start:
                self._episode, self._planned_start, self._expert = status, status.episode_start_ns, None
                self.playing = None
                self.executing.clear()
        if self.ticker is not None:
            self._advance()

    def _observe(self, after_ns: int, time_s: float) -> Observation | None:
        """The newest observation, or None while a stream has nothing from ``after_ns`` on."""
        if any(k not in self._latest or self._latest[k][0] < after_ns for k in _STATE):
            return None
        msg = {k: self._latest[k][1] for k in _STATE}
        try:
            state = pack(RobotVector(decode_pose(msg["left_arm/ee_pose"]),
                                     decode_pose(msg["right_arm/ee_pose"]),
                                     *(decode_joint_state(msg["joint_states"], hand_joint_names(s))
                                       for s in SIDES)))
            tactile = {s: decode_tactile(msg[f"{s}_hand/tactile"])[0] for s in SIDES}
            poses = decode_pose_array(msg["sim/objects"])
        except (ContractError, ValueError) as exc:
            self.get_logger().warning(f"expert: observation rejected: {exc}", throttle_duration_sec=2.0)
            return None
        names = [o["name"] for o in self._task.objects]
        if len(poses) != len(names):
            self.get_logger().warning(f"expert: {len(poses)} object poses for the {len(names)} "
                                      f"objects of {self._task.name}", throttle_duration_sec=2.0)
            return None
        return Observation(time_s, state, tactile, dict(zip(names, poses)))

    def _step(self, now: int) -> bool:
        """Act at sim time ``now``: plan a new episode, or command the next action; True when
        commands were published."""
        with self._lock:
            episode = self._episode
            if episode is not None and self._expert is None:
                if self._task is None or self._task.name != episode.task:
                    try:
                        self._task = load_task(episode.task)
                    except ValueError as exc:
                        self._refuse(episode, exc)
                        return False
                first = self._observe(episode.episode_start_ns, 0.0)
                if first is None:
                    return False
                self._episode = None
                try:
                    self._expert = plan_episode(self._task, episode.seed, first, self.config,
                                                variation_seed=self.variation_seed,
                                                variation_scale=self.variation_scale,
                                                geometry=self.geometry)
                except (NoExpertError, ValueError) as exc:
                    self._refuse(episode, exc)
                    return False
                self._start_ns, self._done_ns = now, None
                self.playing = episode.episode_start_ns
                self.executing.set()
                self.get_logger().info(f"playing {episode.task} seed {episode.seed}")
            expert = self._expert
            if expert is None:
                return False
            obs = self._observe(self.playing or 0, (now - self._start_ns) / 1e9)
        if obs is None:
            return False
        action = expert.action(obs)
        if expert.done and self._done_ns is None:
            self._done_ns = now
            self.executing.clear()
        if self._done_ns is not None and now - self._done_ns >= self.hold_s * 1e9:
            with self._lock:
                if self._expert is expert:
                    self._expert, self.playing = None, None
            return False
        self._publish(action, now)
        return True

    def _refuse(self, episode: EpisodeStatus, exc: Exception) -> None:
        self._episode = None
        self.get_logger().error(f"expert: {exc}")
        self.refused = (episode.episode_start_ns, str(exc))

    def _publish(self, action, stamp_ns: int) -> None:
        for side in SIDES:
            self._pub[f"{side}_arm/ee_command"].publish(
                encode_pose(action[EE_SLICES[side]], stamp_ns=stamp_ns, frame_id=BASE_FRAME))
            self._pub[f"{side}_hand/joint_command"].publish(
                encode_joint_state(hand_joint_names(side), action[HAND_SLICES[side]],
                                   stamp_ns=stamp_ns))


def main(argv: list[str] | None = None) -> int:
    return node_main("star_sim_bridge expert", DESCRIPTION, lambda: [ExpertNode()], argv,
                     params="expert")


if __name__ == "__main__":
    raise SystemExit(main())
