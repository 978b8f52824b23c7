"""A lean message loop for a fixed set of subscriptions: one wait set built once, every ready
subscription drained per wake, the callback called directly.

rclpy's executors rebuild their wait set from every entity of every node before each wait and
run each message through a task and a coroutine: 0.26 CPU s per 1000 messages in
``bench/executors.py`` (single-threaded), which made the recorder cost 0.74 of a core at the
contract's full load. rclpy's EventsExecutor is cheaper (0.09) but cannot call callbacks that
take the message info (rclpy 7.1 raises SystemError), and the recorder needs it (DDS reception
time, publication sequence numbers). :class:`MessageTaker` owns a node that no executor spins,
holds its subscriptions' handles for its lifetime and takes their messages in a thread of its
own, with their message info.
"""
from __future__ import annotations

import threading
from collections.abc import Callable
from contextlib import ExitStack

MessageCallback = Callable[[object, dict], None]
_DRAIN = 64            # messages taken from one subscription per wake (fairness between topics)
_WAIT_NS = 100_000_000


class MessageTaker:
    """Subscriptions on a node of their own, taken in a background thread.

    Create the subscriptions with :meth:`subscribe`, then :meth:`start`; :meth:`stop` joins the
    thread and destroys the node. Callbacks run on the taker's thread, one at a time; one that
    raises is logged (throttled) and counted, and the loop goes on.
    """

    def __init__(self, name: str, *, context, namespace: str = "") -> None:
        from rclpy.node import Node

        self.node = Node(name, namespace=namespace, context=context,
                         start_parameter_services=False)
        self._context = context
        self._entries: list[tuple[object, MessageCallback]] = []
        self._stopping = threading.Event()
        self._wake = self.node.create_guard_condition(lambda: None)
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.callback_errors = 0
        self._cycles = 0                  # wait + drain passes completed
        self._cycle_done = threading.Condition()

    def subscribe(self, msg_type, topic: str, qos, callback: MessageCallback, *, raw: bool = False):
        """A subscription whose messages go to ``callback(message, info)``; returns it."""
        if self._thread is not None:
            raise RuntimeError("subscribe before start(): the wait set is built once")
        subscription = self.node.create_subscription(msg_type, topic, lambda *_: None, qos, raw=raw)
        self._entries.append((subscription, callback))
        return subscription

    def start(self) -> "MessageTaker":
        self._thread = threading.Thread(target=self._run, name=f"star-take-{self.node.get_name()}",
                                        daemon=True)
        self._thread.start()
        return self

    def drain(self, timeout_s: float = 2.0) -> bool:
        """Return once every message delivered before this call has been taken (a full wait and
        drain pass has run since), so a caller that acts next (stops an episode) misses none;
        False if the loop did not get there within ``timeout_s``."""
        if self._thread is None or not self._thread.is_alive():
            return True
        with self._cycle_done:
            target = self._cycles + 2
        self._wake.trigger()
        with self._cycle_done:
            return self._cycle_done.wait_for(
                lambda: self._cycles >= target or not self._thread.is_alive(), timeout_s)

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._wake.trigger()
            self._thread.join(timeout=5.0)
        self.node.destroy_node()

    def _run(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        try:
            with ExitStack() as held:
                for subscription, _ in self._entries:
                    held.enter_context(subscription.handle)
                held.enter_context(self._wake.handle)
                held.enter_context(self._context.handle)
                wait_set = _rclpy.WaitSet(len(self._entries), 1, 0, 0, 0, 0, self._context.handle)
                entries = [(s.handle, s.handle.pointer, s.msg_type, s.raw, cb)
                           for s, cb in self._entries]
                while not self._stopping.is_set() and self._context.ok():
                    wait_set.clear_entities()
                    for handle, *_ in entries:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(self._wake.handle)
                    wait_set.wait(_WAIT_NS)
                    ready = set(wait_set.get_ready_entities("subscription"))
                    while ready and not self._stopping.is_set():
                        for handle, pointer, msg_type, raw, callback in entries:
                            if pointer not in ready:
                                continue
                            for _ in range(_DRAIN):
                                taken = handle.take_message(msg_type, raw)
                                if taken is None:
                                    ready.discard(pointer)
                                    break
                                try:
                                    callback(taken[0], taken[1])
                                except Exception as exc:   # a bug in one callback: say so, go on
                                    self.callback_errors += 1
                                    self.node.get_logger().error(
                                        f"{type(exc).__name__} in the callback of "
                                        f"{handle.get_topic_name()}: {exc}",
                                        throttle_duration_sec=2.0)
                    with self._cycle_done:
                        self._cycles += 1
                        self._cycle_done.notify_all()
        except Exception as exc:       # the context shut down under us
            if self._context.ok() and not self._stopping.is_set():
                self.error = exc
                raise
