"""``ros2 run star_teleop record`` (venv: ``star-record``): Episode recorder: writes contract
topics to rosbag2-compatible MCAP files, one per episode.

Thin shell over ``recording.recorder.EpisodeRecorder``: serialized (``raw=True``)
subscriptions with message info, the contract's start/stop/discard services (a burst of up to
``services.queue_depth`` calls is answered in full; a request it cannot honour is refused with
why), the parameters, and a 1 Hz graph refresh (offered QoS, publisher counts) while recording.
When the node clock jumps back (``use_sim_time`` and a restarted sim) a running episode ends
as failed at the last time of the old clock (its log times would otherwise run backwards); one
log line says so, and the next start begins a fresh episode. A start is refused, with the
one-line fix, while a live stream is stamped on another clock than the node's (sim time next
to a node on wall time: ``recording.clock_check``; ``max_clock_offset_s``, <= 0 skips it).
The recorded streams are taken by :class:`star_msgs_py.taker.MessageTaker` on a node of their
own, ``<name>_streams`` (parameter ``stream_executor``: ``taker``; ``node``: this node's
executor takes them, at about 3x the CPU per message).
"""
from __future__ import annotations

import time

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from star_msgs_py.clock_jumps import ClockJump, watch_clock_jumps
from star_msgs_py.contract import SERVICES, message_class, topic
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.runtime import node_main, topic_parameter
from star_msgs_py.services import contract_service
from star_msgs_py.taker import MessageTaker

from .recording import rosbag2_format as rb
from .recording.clock_check import clock_mismatch, header_stamp_ns
from .recording.episode_metadata import EpisodeInfo
from .recording.episode_writer import RecordedTopic
from .recording.message_definitions import message_definition
from .recording.recorder import EpisodeError, EpisodeRecorder, EpisodeResult
from .recording.recover import episode_files, is_finished
from .recording.settings import RecorderSettings

DESCRIPTION = ("Episode recorder: writes contract topics to rosbag2-compatible MCAP files, one "
               "per episode (services: " + ", ".join(s.name for s in SERVICES.values() if
                                                     s.name.startswith("/recorder")) + ").")
_WARN_PERIOD_S = 2.0


def offered_qos_yaml(profile: QoSProfile) -> dict:
    """A publisher's QoS (from the graph) in rosbag2's version-9 channel-metadata form."""
    return rb.qos_profile_yaml(
        profile.history.short_key, profile.depth, profile.reliability.short_key,
        profile.durability.short_key, deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds, liveliness=profile.liveliness.short_key,
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


class RecorderNode(Node):
    """Subscribes to the configured contract topics and records episodes on request."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("recorder", **node_kwargs)
        config_file = self.declare_parameter("config_file", "").value
        base = RecorderSettings.from_file(config_file or None)
        overrides = {name: self.declare_parameter(name, getattr(base, name)).value
                     for name in ("output_dir", "episode_prefix", "compression", "chunk_size_mb",
                                  "flush_period_s", "fsync", "chunk_crc", "queue_max_mb",
                                  "min_free_space_mb", "direct_io")}
        self.settings = base.with_overrides(**overrides)
        self.declare_parameter("task", "")
        self.declare_parameter("operator", "")
        self.max_clock_offset_s = float(self.declare_parameter("max_clock_offset_s", 300.0).value)
        self._instruction = ""

        sub_group = MutuallyExclusiveCallbackGroup()
        # The recorded streams: taken by a lean loop of their own (star_msgs_py.taker), or by
        # whatever spins this node (stream_executor: node, rclpy's executor: 3x the CPU).
        kind = self.declare_parameter("stream_executor", "taker").value
        if kind not in ("taker", "node"):
            raise ValueError(f"parameter stream_executor must be 'taker' or 'node', got {kind!r}")
        self._taker = (MessageTaker(f"{self.get_name()}_streams", context=self.context,
                                    namespace=self.get_namespace()) if kind == "taker" else None)
        self._subscriptions_by_index = []
        topics = []
        # The newest message of each live stamped stream (None: not stamped or latched), for
        # the clock check at start: one list store per message, read only at a start.
        self._newest: list[bytes | None] = []
        self._stamped: list[bool] = []
        for index, key in enumerate(self.settings.topics):
            spec = topic(key)
            fields = list(message_class(spec.msg_type).get_fields_and_field_types())
            self._stamped.append(fields[:1] == ["header"] and spec.qos != "latched")
            self._newest.append(None)
            qos = subscriber_qos(spec)
            qos = QoSProfile(history=qos.history, depth=self.settings.subscription_depth,
                             reliability=qos.reliability, durability=qos.durability)
            if self._taker is not None:
                sub = self._taker.subscribe(message_class(spec.msg_type),
                                            topic_parameter(self, key), qos, self._callback(index),
                                            raw=True)
            else:
                sub = self.create_subscription(
                    message_class(spec.msg_type), topic_parameter(self, key), self._callback(index),
                    qos, raw=True, callback_group=sub_group)
            self._subscriptions_by_index.append(sub)
            topics.append(RecordedTopic(sub.topic_name, message_definition(spec.msg_type),
                                        latched=spec.qos == "latched", key=key))
        self._instruction_index = next(
            (i for i, key in enumerate(self.settings.topics) if key == "instruction"), None)
        self.recorder = EpisodeRecorder(topics, self.settings, on_episode_end=self._episode_failed)

        service_group = MutuallyExclusiveCallbackGroup()
        for key, handler in (("recorder/start", self._start), ("recorder/stop", self._stop),
                             ("recorder/discard", self._discard)):
            contract_service(self, key, handler, callback_group=service_group)
        self.create_timer(1.0, self._refresh_graph, callback_group=service_group)
        self._clock_jumps = watch_clock_jumps(self, self._on_clock_jump)
        if self._taker is not None:
            self._taker.start()
        self._warn_unfinished()
        self.get_logger().info(
            f"recording {len(topics)} topics to {self.settings.output_path} "
            f"(compression {self.settings.compression}, flush every "
            f"{self.settings.flush_period_s} s); call {SERVICES['recorder/start'].name} to start")

    # -- subscriptions ----------------------------------------------------------------------
    def _callback(self, index: int):
        use_sim_time = self.get_parameter("use_sim_time").value
        clock = self.get_clock()
        stamped, newest = self._stamped[index], self._newest

        def on_message(data: bytes, info: dict) -> None:
            if stamped:
                newest[index] = data
            receive_ns = (clock.now().nanoseconds if use_sim_time
                          else info.get("received_timestamp") or time.time_ns())
            if index == self._instruction_index:
                self._remember_instruction(data)
            if not self.recorder.offer(index, data, receive_ns,
                                       info.get("publication_sequence_number")):
                self.get_logger().warning(
                    f"dropping messages on {self.recorder.topics[index].name}: the writer is "
                    f"{self.settings.queue_max_mb:.0f} MB behind (disk too slow?); counted in "
                    f"the episode's star_recorder metadata",
                    throttle_duration_sec=_WARN_PERIOD_S)
        return on_message

    def _remember_instruction(self, data: bytes) -> None:
        try:
            self._instruction = deserialize_message(data, String).data
        except Exception as exc:  # a malformed instruction is still recorded as it came
            self.get_logger().warning(f"cannot decode /star/instruction: {exc}",
                                      throttle_duration_sec=_WARN_PERIOD_S)

    def _refresh_graph(self) -> None:
        if self.recorder.recording is None:
            return
        self._update_graph()

    def _update_graph(self) -> None:
        for index, sub in enumerate(self._subscriptions_by_index):
            infos = self.get_publishers_info_by_topic(sub.topic_name)
            self.recorder.set_topic_graph(index, [offered_qos_yaml(i.qos_profile) for i in infos],
                                          len(infos))

    # -- services ---------------------------------------------------------------------------
    def _info(self) -> EpisodeInfo:
        # get_parameter: the values set since the node started (set_parameters replaces them)
        return EpisodeInfo(task=str(self.get_parameter("task").value), instruction=self._instruction,
                           operator=str(self.get_parameter("operator").value))

    def _clock_mismatch(self) -> str | None:
        """Why the live streams' stamps are on another clock than this node's, or None."""
        if self.max_clock_offset_s <= 0:
            return None
        stamps = {}
        for index, data in enumerate(self._newest):
            stamp = None if data is None else header_stamp_ns(data)
            if stamp is not None:
                stamps[self.recorder.topics[index].name] = stamp
        return clock_mismatch(self.get_clock().now().nanoseconds,
                              bool(self.get_parameter("use_sim_time").value), stamps,
                              self.max_clock_offset_s)

    def _start(self, request, response):
        mismatch = self._clock_mismatch()
        if mismatch is not None:
            response.success, response.message = False, f"refused: {mismatch}"
            self.get_logger().error(f"cannot start an episode: {mismatch}")
            return response
        self._update_graph()
        try:
            episode = self.recorder.start(self._info(), self.get_clock().now().nanoseconds)
        except EpisodeError as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(f"cannot start an episode: {exc}")
            return response
        if not self._instruction:
            self.get_logger().warning("recording without an instruction on /star/instruction")
        response.success, response.message = True, str(episode.path)
        self.get_logger().info(f"episode {episode.name} recording to {episode.path}")
        return response

    def _stop(self, request, response):
        return self._finish(response, discard=False)

    def _discard(self, request, response):
        return self._finish(response, discard=True)

    def _finish(self, response, *, discard: bool):
        now = self.get_clock().now().nanoseconds
        if self._taker is not None and not self._taker.drain():
            self.get_logger().warning("the stream taker did not drain within 2 s: messages "
                                      "delivered just before this request may be missing")
        try:
            result = (self.recorder.discard(now) if discard
                      else self.recorder.stop(now, info=self._info()))
        except EpisodeError as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().warning(f"{'discard' if discard else 'stop'} refused: {exc}")
            return response
        response.success = result.outcome != "failed"
        response.message = result.summary()
        (self.get_logger().info if response.success else self.get_logger().error)(result.summary())
        return response

    def _on_clock_jump(self, jump: ClockJump) -> str:
        before_ns = self.get_clock().now().nanoseconds - jump.delta_ns   # the old clock's last
        name = self.recorder.end(before_ns, f"ended: {jump.describe()}")
        return (f"episode {name} ended as failed at the old clock's last time" if name
                else "no episode was recording")

    def _episode_failed(self, result: EpisodeResult) -> None:
        self.get_logger().error(result.summary())

    def _warn_unfinished(self) -> None:
        out = self.settings.output_path
        if not out.is_dir():
            return
        unfinished = [p for d in sorted(out.iterdir()) if d.is_dir()
                      for p in episode_files(d) if not is_finished(p)]
        if unfinished:
            self.get_logger().warning(
                f"{len(unfinished)} unfinished episode file(s) in {out} (recorder crash?): "
                f"`star-recover {' '.join(str(p.parent) for p in unfinished)}` makes them "
                f"readable")

    def destroy_node(self) -> None:
        if self._taker is not None:
            self._taker.stop()          # no more messages, then the episode is closed
        result = self.recorder.shutdown(self.get_clock().now().nanoseconds)
        if result is not None:
            self.get_logger().info(f"shutdown: {result.summary()}")
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main("star_teleop record", DESCRIPTION, lambda: [RecorderNode()], argv,
                     params="record")


if __name__ == "__main__":
    raise SystemExit(main())
