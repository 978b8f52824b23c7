"""In-process ROS 2 test harness: real rclpy nodes spun by a background executor.

Every node under test is created with ``context=harness.context`` so tests never share
global rclpy state; messages travel through real Fast DDS on this test run's private domain.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile

from star_msgs_py.contract import message_class
from star_msgs_py.runtime import SpinThread


class Inbox:
    """Messages received on one subscription, with blocking waits."""

    def __init__(self) -> None:
        self.messages: list = []
        self.receive_times: list[float] = []
        self._cond = threading.Condition()

    def __call__(self, msg) -> None:
        with self._cond:
            self.messages.append(msg)
            self.receive_times.append(time.monotonic())
            self._cond.notify_all()

    def __len__(self) -> int:
        with self._cond:
            return len(self.messages)

    @property
    def last(self):
        with self._cond:
            return self.messages[-1] if self.messages else None

    def wait_for(self, count: int = 1, timeout: float = 10.0) -> list:
        """Block until ``count`` messages arrived; raise AssertionError naming the shortfall."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while len(self.messages) < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"got {len(self.messages)} of {count} messages "
                                         f"within {timeout} s")
                self._cond.wait(left)
            return list(self.messages)

    def clear(self) -> None:
        with self._cond:
            self.messages.clear()
            self.receive_times.clear()


class RosHarness:
    """Nodes, publishers and inboxes for one test, each node spinning in a background thread."""

    def __init__(self, context) -> None:
        self.context = context
        self._nodes: list[Node] = []
        self._spin = SpinThread(context=context).start()
        self.probe = self.node("test_probe")

    def node(self, name: str, **kwargs) -> Node:
        """A plain node in the test's context, spinning."""
        return self.add(Node(name, context=self.context, **kwargs))

    def add(self, node: Node) -> Node:
        """Spin a node under test (it must have been created with ``context=self.context``)."""
        self._nodes.append(node)
        self._spin.add(node)
        return node

    def subscribe(self, topic: str, msg_type: str | type, qos: QoSProfile | int = 10,
                  *, raw: bool = False) -> Inbox:
        inbox = Inbox()
        cls = message_class(msg_type) if isinstance(msg_type, str) else msg_type
        self.probe.create_subscription(cls, topic, inbox, qos, raw=raw)
        return inbox

    def publisher(self, topic: str, msg_type: str | type, qos: QoSProfile | int = 10):
        cls = message_class(msg_type) if isinstance(msg_type, str) else msg_type
        return self.probe.create_publisher(cls, topic, qos)

    def wait_until(self, predicate: Callable[[], bool], timeout: float = 10.0,
                   what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            time.sleep(0.01)

    def wait_for_subscribers(self, publisher, count: int = 1, timeout: float = 10.0) -> None:
        self.wait_until(lambda: publisher.get_subscription_count() >= count, timeout,
                        f"{count} subscriber(s) on {publisher.topic_name}")

    def publish_until(self, publisher, msg, inbox: Inbox, count: int = 1,
                      timeout: float = 10.0, period: float = 0.05) -> list:
        """Publish ``msg`` repeatedly until ``inbox`` holds ``count`` messages (best-effort safe)."""
        deadline = time.monotonic() + timeout
        while len(inbox) < count:
            if time.monotonic() > deadline:
                raise AssertionError(f"{publisher.topic_name}: got {len(inbox)} of {count} "
                                     f"messages within {timeout} s")
            publisher.publish(msg)
            time.sleep(period)
        return inbox.wait_for(count, timeout=1.0)

    def publish_while(self, publisher, msg, predicate: Callable[[], bool], timeout: float = 10.0,
                      what: str = "effect", period: float = 0.05) -> None:
        """Publish ``msg`` every ``period`` while ``predicate()`` holds: a best-effort sample may
        be dropped, so it is resent until its effect shows."""
        deadline = time.monotonic() + timeout
        while predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"{publisher.topic_name}: no {what} within {timeout} s")
            publisher.publish(msg)
            time.sleep(period)

    def close(self) -> None:
        self._spin.stop()
        for node in reversed(self._nodes):
            node.destroy_node()
        self._nodes.clear()


def init_context():
    """A fresh rclpy context, initialised (the caller shuts it down)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    return context
