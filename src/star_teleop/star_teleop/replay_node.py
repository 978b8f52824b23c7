"""``ros2 run star_teleop replay`` (venv: ``star-replay``): teleoperation inputs without hardware.

Publishes the glove, tracker and paddle streams either from an MCAP file (``mcap_path``:
rosbag2's MCAP, or any MCAP with ``ros2msg`` schemas and CDR messages, e.g. the recorder's) at
their recorded pace, or generated (``motion:=session``): both hands cycling through the human
motions of :mod:`star_teleop.motions` with moving wrist trackers and one engage press.
Header stamps are rewritten to the publish time unless ``restamp:=false``; playback starts
after ``delay_s`` (default 1 s) so subscribers are discovered first.

Engagement is explicit (``engage``, default true): before playing, the replay sets the glove
node's ``engaged`` parameter to true (node ``glove_node``) and publishes the paddle stream with
its engage button released, so engage presses in the recording or the generated session never
toggle teleoperation (a second replay used to disengage it). ``engage:=false`` plays the paddle
as recorded and leaves the glove node alone. The node exits once the replay finished (status
1 if it failed), unless ``loop:=true``.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Iterator

from rcl_interfaces.srv import SetParameters
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Joy

from star_msgs_py.contract import SIDES, message_class
from star_msgs_py.joint_codec import encode_joint_state
from star_msgs_py.pose_codec import encode_pose
from star_msgs_py.runtime import call_service, contract_publisher, node_main

from .glove.model import GloveKinematics
from .motions import teleop_session
from .teleop_config import load_teleop_config

DESCRIPTION = ("Replay glove, tracker and paddle streams from an MCAP file, or publish a "
               "generated session of human hand motions.")
STREAMS: tuple[str, ...] = tuple([f"glove/{s}" for s in SIDES] + [f"tracker/{s}" for s in SIDES]
                                 + ["paddle"])


def mcap_samples(path: str, topics: dict[str, str]) -> Iterator[tuple[float, str, object]]:
    """``(seconds since the first message, stream key, message)`` of ``topics`` (key -> name)
    in an MCAP file, in log-time order."""
    from mcap.reader import make_reader

    by_name = {name: key for key, name in topics.items()}
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        first = None
        for schema, channel, message in reader.iter_messages(topics=list(by_name)):
            if channel.message_encoding != "cdr" or schema is None:
                raise ValueError(f"{path}: channel {channel.topic} is not ROS 2 CDR "
                                 f"(encoding {channel.message_encoding!r})")
            cls = message_class(schema.name)
            first = message.log_time if first is None else first
            yield (message.log_time - first) * 1e-9, by_name[channel.topic], \
                deserialize_message(message.data, cls)


def generated_samples(duration_s: float, rate_hz: float, config_file: str | None
                      ) -> Iterator[tuple[float, str, object]]:
    """A generated session as ROS messages."""
    config = load_teleop_config(config_file)
    gloves = {side: GloveKinematics(side, config.glove) for side in SIDES}
    for sample in teleop_session(gloves, duration_s, rate_hz,
                                 engage_button=config.paddle.buttons["engage"]):
        kind = sample.stream.split("/")[0]
        if kind == "glove":
            msg = encode_joint_state(sample.names, sample.values)
        elif kind == "tracker":
            msg = encode_pose(sample.values, frame_id="tracker_world")
        else:
            msg = Joy(buttons=[int(b) for b in sample.values])
        yield sample.time_s, sample.stream, msg


class ReplayNode(Node):
    """Publishes one source's samples on a thread, paced by the recorded/generated times."""

    def __init__(self, **node_kwargs):
        super().__init__("star_teleop_replay", **node_kwargs)
        mcap_path = self.declare_parameter("mcap_path", "").value
        motion = self.declare_parameter("motion", "").value
        self.loop = bool(self.declare_parameter("loop", False).value)
        self.speed = float(self.declare_parameter("speed", 1.0).value)
        self.restamp = bool(self.declare_parameter("restamp", True).value)
        self.delay_s = float(self.declare_parameter("delay_s", 1.0).value)   # DDS discovery
        # Then wait (at most this long) until every stream has a subscriber: a reliable sample
        # published before its subscriber matched is lost, e.g. the session's engage press.
        self.wait_for_subscribers_s = float(
            self.declare_parameter("wait_for_subscribers_s", 10.0).value)
        duration = float(self.declare_parameter("duration_s", 12.0).value)
        rate = float(self.declare_parameter("rate_hz", 60.0).value)
        config_file = self.declare_parameter("config_file", "").value or None
        self.engage = bool(self.declare_parameter("engage", True).value)
        self.glove_node = self.declare_parameter("glove_node", "star_glove_teleop").value
        if bool(mcap_path) == bool(motion):
            self._refuse("set exactly one of the parameters mcap_path or motion (:=session)")
        if motion and motion != "session":
            self._refuse(f"motion must be 'session', got {motion!r}")
        if self.speed <= 0:
            self._refuse(f"speed must be > 0, got {self.speed}")
        self.publishers_by_stream = {key: contract_publisher(self, key) for key in STREAMS}
        topics = {key: pub.topic_name for key, pub in self.publishers_by_stream.items()}
        if mcap_path:
            self._source = lambda: mcap_samples(mcap_path, topics)
        else:
            self._source = lambda: generated_samples(duration, rate, config_file)
        self._engage_button = load_teleop_config(config_file).paddle.buttons["engage"]
        self.published = {key: 0 for key in STREAMS}
        self.finished = threading.Event()
        self.exit_requested = threading.Event()    # node_main ends the process when set
        self.exit_code = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True, name="star-replay")
        self._thread.start()

    def _refuse(self, why: str) -> None:
        Node.destroy_node(self)
        raise ValueError(why)

    def _play(self) -> None:
        try:
            if self._stop.wait(self.delay_s) or not self._await_subscribers():
                return
            if self.engage:
                self._engage_glove()
            while not self._stop.is_set():
                start = time.monotonic()
                for t, key, msg in self._source():
                    delay = start + t / self.speed - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        return
                    if self.restamp and hasattr(msg, "header"):
                        msg.header.stamp = self.get_clock().now().to_msg()
                    if self.engage and key == "paddle":
                        msg = self._released_engage(msg)
                    self.publishers_by_stream[key].publish(msg)
                    self.published[key] += 1
                if not self.loop:
                    break
            for pub in self.publishers_by_stream.values():   # delivered before the exit
                pub.wait_for_all_acked(Duration(seconds=1.0))
            self.get_logger().info(f"replay finished: {self.published}")
        except Exception as exc:   # a broken file must end the replay loudly, not silently
            self.get_logger().error(f"replay failed: {type(exc).__name__}: {exc}")
            self.exit_code = 1
        finally:
            self.finished.set()
            if not self._stop.is_set():
                self.exit_requested.set()

    def _released_engage(self, msg: Joy) -> Joy:
        """The paddle message with its engage button released (engagement is explicit)."""
        if len(msg.buttons) <= self._engage_button or not msg.buttons[self._engage_button]:
            return msg
        buttons = list(msg.buttons)
        buttons[self._engage_button] = 0
        return Joy(header=msg.header, axes=msg.axes, buttons=buttons)

    def _engage_glove(self) -> None:
        """Set the glove node's ``engaged`` parameter to true; warn if it does not answer."""
        name = self.glove_node if self.glove_node.startswith("/") else f"/{self.glove_node}"
        request = SetParameters.Request(parameters=[
            Parameter("engaged", value=True).to_parameter_msg()])
        try:
            # By now the glove node's subscriptions matched, if it runs: it is discovered.
            response = call_service(self, SetParameters, f"{name}/set_parameters", request,
                                    timeout_s=2.0)
        except TimeoutError as exc:
            self.get_logger().warning(f"engage: no glove node {name} answered ({exc}); "
                                      f"replaying without engaging it")
            return
        result = response.results[0]
        if result.successful:
            self.get_logger().info(f"engage: {name} engaged")
        else:
            self.get_logger().warning(f"engage: {name} refused: {result.reason}")

    def _await_subscribers(self) -> bool:
        """Wait until every stream's publisher is matched (or the wait runs out); False if stopped."""
        deadline = time.monotonic() + self.wait_for_subscribers_s
        while True:
            unmatched = [key for key, pub in self.publishers_by_stream.items()
                         if pub.get_subscription_count() == 0]
            if not unmatched:
                return True
            if time.monotonic() >= deadline:
                self.get_logger().warning(f"replaying although nobody subscribes to {unmatched}")
                return True
            if self._stop.wait(0.05):
                return False

    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return node_main("star_teleop replay", DESCRIPTION, lambda: [ReplayNode()], argv,
                     params="replay")


if __name__ == "__main__":
    raise SystemExit(main())
