"""``ros2 run star_policy infer`` (venv: ``star-infer``): the VTLA policy driving the robot.

Thin ROS shell around :mod:`star_policy.control`: subscribes to the contract observation topics
(three cameras, both tactile clouds, ``/joint_states``, both ``ee_pose``, the latched
``/star/instruction``; keep-last 1, so a slow node always sees the newest sample), decodes them
with the star_msgs_py codecs into an :class:`ObservationCache`; an :class:`InferenceWorker`
thread runs the model off the executor; a timer at ``rate_hz`` (node clock: ``use_sim_time``
is honoured) publishes both ``ee_command`` and both hands' ``joint_command`` from the chunk,
hand joints kept inside the hand's ranges (config/robot/hand.yaml).

Parameters: ``checkpoint`` (a training checkpoint directory, e.g. ``runs/x/checkpoints/last``;
default: the shipped policy, config/policies/default), ``server`` (``ws://host:port`` of a
``star-serve``: the model runs there, :mod:`star_policy.serving.client`; the node learns the
model's inputs from its metadata at start, and a lost connection holds the robot like a stale
stream while it reconnects with back-off, ``remote.*``), ``replay_dataset`` (an exported sim dataset: instead of a
model, answer each observation with the recorded chunk of the running episode's seed,
:mod:`star_policy.control.replay`; the node then also follows ``/star/episode_status``),
``config_file`` (default config/policy.yaml) and every setting of that file by its dotted name
(``replan_steps``, ``limits.max_ee_step_m``, ``max_age_s.cameras``, ...), ``enabled``
(settable live: false stops commanding; true starts afresh from new observations),
``topics.<key>`` to remap a contract topic. ``rtc.enabled``: real-time chunking, each chunk
computed as a continuation of the executing one (its steps due during the measured latency
frozen, the overlap guided toward it: :meth:`PolicyController.rtc_guide`, model/rtc.py). Bad messages, stale streams, refused chunks and
model errors each log one throttled warning and the node holds its last command.
``lockstep.enabled`` (evaluation): ticks follow the sim instead of the timer and the node
permits the sim's progress (:mod:`star_policy.lockstep_link`); observations are then
subscribed reliably. When the node clock jumps back (the sim restarted, sim time starts again
at 0) or switches clocks, the node starts afresh as on ``enabled`` and logs one line
(:mod:`star_msgs_py.clock_jumps`).
"""
from __future__ import annotations

import os
import time

import rclpy.clock
import torch
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import SetParametersResult

from star_msgs_py import contract
from star_msgs_py.clock_jumps import ClockJump, watch_clock_jumps
from star_msgs_py.contract import BASE_FRAME, CAMERAS, POLICY_NODE_NAME, SIDES, hand_joint_names
from star_msgs_py.episode_codec import decode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.image_codec import decode_image
from star_msgs_py.joint_codec import decode_joint_state, encode_joint_state
from star_msgs_py.pose_codec import decode_pose, encode_pose
from star_msgs_py.qos import qos_for, subscriber_qos
from star_msgs_py.runtime import contract_publisher, node_main, topic_parameter
from star_msgs_py.stamps import stamp_to_ns
from star_msgs_py.tactile_codec import decode_tactile
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES
from star_sim_bridge.description.hand import load_hand_spec

from .control.chunking import ActionChunker
from .control.controller import PolicyController
from .control.observations import INSTRUCTION, ObservationCache, Snapshot, stream_keys
from .control.replay import ReplayPolicy
from .control.safety import hand_joint_bounds
from .control.settings import PolicySettings
from .control.worker import InferenceWorker
from .lockstep_link import LockstepLink
from .model.checkpoint import default_checkpoint
from .model.policy import ChunkGuide, VTLAPolicy
from .serving.client import Backoff, RemotePolicy, ServerError

DESCRIPTION = "VTLA policy node: turns observations into 50-step action chunks and publishes commands."
_THROTTLE_S = 2.0
_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


class PolicyNode(Node):
    """Observations in, arm and hand commands out, at the control rate."""

    def __init__(self, **node_kwargs):
        super().__init__(POLICY_NODE_NAME, **node_kwargs)
        checkpoint = self.declare_parameter("checkpoint", "").value
        replay = self.declare_parameter("replay_dataset", "").value
        config_file = self.declare_parameter("config_file", "").value or None
        flat = {name: self.declare_parameter(name, default).value
                for name, default in PolicySettings.load(config_file).flat().items()}
        self.settings = s = PolicySettings.from_flat(flat)
        if not checkpoint and not replay and not s.server:
            checkpoint = str(default_checkpoint())
            self.get_logger().info(f"no 'checkpoint' given: the shipped policy {checkpoint}")
        if s.rtc.enabled and (s.temporal_ensemble or replay):
            raise ValueError("rtc.enabled is a chunk-execution mode of its own: not with "
                             "temporal_ensemble or replay_dataset")
        if s.inference.dtype not in _DTYPES:
            raise ValueError(f"inference.dtype must be one of {sorted(_DTYPES)}")
        self.policy = self.replay = self.remote = None
        if s.server and not replay:
            meta = self._connect_server(s)
            cameras, tactile, size = tuple(meta["cameras"]), meta["use_tactile"], meta["image_size"]
            horizon, name = meta["action_horizon"], f"{meta.get('model', '?')} on {s.server}"
        elif replay:                      # the model's inputs: every camera and touch, at 224
            self.replay = ReplayPolicy(replay)
            cameras, tactile, size = tuple(CAMERAS), True, 224
            horizon, name = self.replay.horizon, "replay"
            self._follow_episodes()
        else:
            torch.set_num_threads(s.inference.torch_threads())
            self.policy = VTLAPolicy.from_checkpoint(checkpoint, device=s.inference.device,
                                                     dtype=_DTYPES[s.inference.dtype],
                                                     mask_tactile=s.inference.mask_tactile)
            cfg = self.policy.model.cfg
            cameras, tactile, size = cfg.vision.cameras, cfg.recipe.use_tactile, cfg.vision.image_size
            horizon, name = cfg.action_horizon, cfg.name
        keys = stream_keys(cameras, tactile)
        cache = ObservationCache(cameras, tactile, size, s.stream_max_age_s(keys))
        chunker = ActionChunker(s.rate_hz, horizon, s.replan_steps,
                                s.ensemble_decay if s.temporal_ensemble else None)
        self.controller = PolicyController(cache, chunker, s.limits,
                                           hand_joint_bounds(load_hand_spec()["actuated"]))
        self.rejected: dict[str, int] = {}
        self._last_warning: dict[str, float] = {}
        self._hand_names = {side: hand_joint_names(side) for side in SIDES}
        for key in keys:
            self._subscribe(key)
        self._pub = {key: contract_publisher(self, key) for side in SIDES
                     for key in (f"{side}_arm/ee_command", f"{side}_hand/joint_command")}
        if not self.declare_parameter("enabled", True).value:
            self.controller.reset(0, enabled=False)
        self.lockstep = LockstepLink(self) if s.lockstep.enabled else None
        self.add_on_set_parameters_callback(self._on_parameters)
        self._chunks = 0
        self.worker = InferenceWorker(self.controller, self._infer, self._now_ns, self._warn,
                                      self.lockstep.chunk_done if self.lockstep else None).start()
        if self.lockstep is None:
            self.create_timer(1.0 / s.rate_hz, self._tick)
        self._clock_jumps = watch_clock_jumps(self, self._on_clock_jump)
        if s.stats_period_s > 0:
            self._stats_from: dict[str, int] = {}
            self.create_timer(s.stats_period_s, self._log_stats,
                              clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        if self.replay:
            source = f"{len(self.replay.episodes)} recorded episodes of {replay}"
        elif self.remote:
            source = (f"star-serve ({meta.get('num_parameters', 0) / 1e6:.1f} M parameters, "
                      f"{meta.get('device', '?')})")
        else:
            source = f"{checkpoint}: {self.policy.model.num_parameters() / 1e6:.1f} M parameters"
        self.get_logger().info(
            f"policy {name} from {source}, commands at {s.rate_hz:g} Hz, a new chunk every "
            f"{s.replan_steps} steps{', temporal ensembling' if s.temporal_ensemble else ''}"
            f"{', real-time chunking' if s.rtc.enabled else ''}")

    def _connect_server(self, s: PolicySettings) -> dict:
        """Connect to ``server`` (retrying with back-off up to ``remote.startup_timeout_s``);
        its metadata says which cameras, touch, image size and horizon the model takes."""
        r = s.remote
        self.remote = RemotePolicy(s.server, token=r.token or os.environ.get("STAR_SERVE_TOKEN"),
                                   timeout_s=r.timeout_s,
                                   backoff=Backoff(r.reconnect_min_s, r.reconnect_max_s),
                                   on_event=self._on_server_event)
        deadline = time.monotonic() + r.startup_timeout_s
        while True:
            try:
                return self.remote.connect()
            except ServerError as exc:
                wait = self.remote.backoff.next_try_s - time.monotonic()
                if time.monotonic() + wait > deadline:
                    raise ValueError(f"policy server {s.server} not reachable within "
                                     f"{r.startup_timeout_s:g} s: {exc}") from exc
                self.get_logger().info(f"waiting for the policy server: {exc}")
                time.sleep(max(0.0, wait))

    def _on_server_event(self, kind: str, text: str) -> None:
        """The remote connection went down or came back (worker thread): say so once."""
        if kind == "lost":
            self.controller.set_source_problem(f"policy server unreachable: {text}")
            self.get_logger().warning(f"policy server connection lost, holding the robot and "
                                      f"reconnecting with back-off: {text}")
        else:
            self.get_logger().info(f"policy server: {text}")

    # -- observations ---------------------------------------------------------------------------
    def _subscribe(self, key: str) -> None:
        spec = contract.topic(key)
        if key == INSTRUCTION:
            qos = qos_for(spec)
        else:
            base = subscriber_qos(spec)
            qos = QoSProfile(depth=1, history=base.history, durability=base.durability,
                             reliability=(ReliabilityPolicy.RELIABLE if self.settings.lockstep.enabled
                                          else base.reliability))
        self.create_subscription(contract.message_class(spec.msg_type), topic_parameter(self, key),
                                 lambda msg, k=key: self._on_observation(k, msg), qos)

    def _decode(self, key: str, msg):
        if key == INSTRUCTION:
            return self._now_ns(), str(msg.data)
        stamp = stamp_to_ns(msg.header.stamp)
        if key.endswith("/image"):
            return stamp, decode_image(msg, as_rgb=True)     # a view that keeps msg.data alive
        if key.endswith("/tactile"):
            return stamp, decode_tactile(msg)[0]
        if key == "joint_states":
            return stamp, {s: decode_joint_state(msg, n) for s, n in self._hand_names.items()}
        return stamp, decode_pose(msg)

    def _on_observation(self, key: str, msg) -> None:
        try:
            stamp, value = self._decode(key, msg)
        except (ContractError, ValueError) as exc:
            self.rejected[key] = self.rejected.get(key, 0) + 1
            self._warn(f"bad {key}", f"{key} message rejected, the previous sample stays: {exc}")
            return
        self.controller.cache.put(key, stamp, value)
        self.worker.notify()
        if self.lockstep is not None:
            self.lockstep.advance()

    def _follow_episodes(self) -> None:
        """Replay: tell the replay policy which sim episode runs (task, seed, start)."""
        spec = contract.topic("episode/status")

        def on_status(msg) -> None:
            try:
                status = decode_episode_status(msg)
            except ContractError as exc:
                self._warn("bad episode/status", f"episode status rejected: {exc}")
                return
            self.replay.start_episode(status.task, status.seed, status.episode_start_ns)
        self.create_subscription(contract.message_class(spec.msg_type),
                                 topic_parameter(self, "episode/status"), on_status,
                                 subscriber_qos(spec))

    # -- inference ------------------------------------------------------------------------------
    def _infer(self, snapshot: Snapshot):
        if self.replay is not None:
            return self.replay.chunk(snapshot.observed_ns)
        observation = snapshot.observation
        seed = self.settings.inference.seed
        self._chunks += 1
        rtc = self._rtc_guide(snapshot) if self.settings.rtc.enabled else None
        if self.remote is not None:
            chunk = self.remote.infer(observation, seed=None if seed < 0 else seed + self._chunks,
                                      num_steps=self.settings.inference.num_steps, rtc=rtc)
            self.controller.set_source_problem(None)
            return chunk
        return self.policy.infer(observation.images, observation.tactile_images, observation.state,
                                 observation.instruction,
                                 seed=None if seed < 0 else seed + self._chunks,
                                 num_steps=self.settings.inference.num_steps, rtc=rtc)

    def _rtc_guide(self, snapshot: Snapshot) -> ChunkGuide | None:
        """The executing chunk's targets at this snapshot's steps, for the model to continue."""
        guide = self.controller.rtc_guide(snapshot)
        if guide is None:
            return None
        rows, frozen, overlap = guide
        return ChunkGuide(rows, frozen, overlap,
                          self.settings.rtc.max_guidance)

    # -- commands -------------------------------------------------------------------------------
    def _tick(self) -> None:
        now = self._now_ns()
        tick = self.controller.tick(now)
        if tick.hold is not None and tick.hold != "disabled":
            self._warn("hold: " + tick.hold.split(":")[0], f"holding the last command: {tick.hold}")
        if tick.command is not None:
            self._publish(tick.command, now)

    def _publish(self, command, stamp_ns: int) -> None:
        for side in SIDES:
            self._pub[f"{side}_arm/ee_command"].publish(
                encode_pose(command[EE_SLICES[side]], stamp_ns=stamp_ns, frame_id=BASE_FRAME))
            self._pub[f"{side}_hand/joint_command"].publish(
                encode_joint_state(self._hand_names[side], command[HAND_SLICES[side]],
                                   stamp_ns=stamp_ns))

    def _log_stats(self) -> None:
        """One info line: chunks, model time and observation -> first command latency since the
        last line (node clock), and what the counters did."""
        before = self._stats_from
        counts = {k: v - before.get(k, 0) for k, v in self.controller.counts.items()
                  if v != before.get(k, 0)}
        self._stats_from = dict(self.controller.counts)
        if not counts:
            return
        new = counts.get("chunks", 0)
        timings = list(self.controller.timings)[-new:] if new else []
        inference = list(self.worker.inference_s)[-new:] if new else []
        latency = [t.first_command_ns - t.newest_sample_ns for t in timings if t.first_command_ns]
        median = lambda xs: sorted(xs)[len(xs) // 2] if xs else float("nan")  # noqa: E731
        server = (f" (last on the server: {self.remote.last_timing.get('server_infer_ms', 0):.0f} ms)"
                  if self.remote is not None else "")
        self.get_logger().info(
            f"stats: {new} chunks, model {1e3 * median(inference):.0f} ms{server}, newest "
            f"observation -> first command {median(latency) / 1e6:.0f} ms (medians); {counts}")

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "enabled":
                if param.type_ != Parameter.Type.BOOL:
                    return SetParametersResult(successful=False, reason="enabled must be a bool")
                if self.lockstep is not None:
                    self.lockstep.set_enabled(param.value)
                else:
                    self.controller.reset(self._now_ns(), enabled=param.value)
                self.get_logger().info("enabled: starting afresh from new observations"
                                       if param.value else "disabled: no commands")
        return SetParametersResult(successful=True)

    def _on_clock_jump(self, jump: ClockJump) -> str:
        """Chunks, the last command and observations are stamped in the old time: drop them."""
        if self.lockstep is not None:
            self.lockstep.scheduler.clock_jumped()
        else:
            self.controller.reset(self._now_ns(), enabled=self.controller.enabled)
        return ("starting afresh from new observations" if self.controller.enabled
                else "dropped the old observations (disabled)")

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _warn(self, kind: str, text: str) -> None:
        """One warning per kind every couple of seconds (wall time)."""
        now = time.monotonic()
        if now - self._last_warning.get(kind, -1e9) >= _THROTTLE_S and self.context.ok():
            self._last_warning[kind] = now
            self.get_logger().warning(text)

    def destroy_node(self) -> None:
        self.worker.stop()
        if self.remote is not None:
            self.remote.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main("star_policy infer", DESCRIPTION, lambda: [PolicyNode()], argv,
                     params="infer")


if __name__ == "__main__":
    raise SystemExit(main())
