"""The simulated robot and other nodes in one process, driven through the sim's ROS interface.

:class:`SimSession` owns an rclpy context, spins its nodes in a background executor, and runs
episodes the way an external tool would: the sim's ``task``/``seed`` parameters through the
parameter service, the ``/sim/reset`` Trigger, ``/star/episode_status`` for the outcome and
``/clock`` for sim time. With ``launch_sim=False`` it drives a sim running elsewhere on the
same DDS domain. Used by ``star-collect`` and ``star-eval``.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions

from star_msgs_py import contract
from star_msgs_py.contract import SERVICES, SIM_NODE_NAME
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status
from star_msgs_py.qos import subscriber_qos
from star_msgs_py.runtime import SpinThread, short_gil_switch_interval

SIM_TIME = Parameter("use_sim_time", value=True)


def wait_for(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``predicate`` until true; TimeoutError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.01)


def call(future, timeout: float, what: str):
    """The result of an rclpy future completed by the background executor."""
    wait_for(future.done, timeout, what)
    return future.result()


class SimSession:
    """In-process sim (optional) plus caller-supplied nodes, and episode control over ROS."""

    def __init__(self, *, task: str, seed: int = 0, realtime: bool = False,
                 render_size: int = 224, tactile_noise: bool = True, launch_sim: bool = True,
                 lockstep: bool = False, disturbance_seed: int | None = None):
        short_gil_switch_interval()       # many busy threads share this interpreter
        self.context = rclpy.Context()
        # No rclpy signal handlers: SIGINT/SIGTERM unwind the caller (star_msgs_py.stop_signals)
        # through close(), instead of shutting the context down under the running nodes.
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.nodes: list[Node] = []
        self.sim = None
        self._spin = SpinThread(context=self.context).start()
        self.probe = self.add(Node("star_session", context=self.context,
                                   parameter_overrides=[SIM_TIME]))
        self._status: EpisodeStatus | None = None
        self._status_lock = threading.Lock()
        spec = contract.topic("episode/status")
        self.probe.create_subscription(contract.message_class(spec.msg_type), spec.name,
                                       self._on_status, subscriber_qos(spec))
        self._reset = self.probe.create_client(contract.service_class(SERVICES["sim/reset"].srv_type),
                                               SERVICES["sim/reset"].name)
        self._params = AsyncParameterClient(self.probe, SIM_NODE_NAME)
        if launch_sim:
            from star_sim_bridge.sim_node import SimNode

            self.sim = self.add(SimNode(context=self.context, parameter_overrides=[
                Parameter("task", value=task), Parameter("seed", value=int(seed)),
                Parameter("realtime", value=realtime), Parameter("tactile_noise", value=tactile_noise),
                Parameter("render_width", value=render_size),
                Parameter("render_height", value=render_size),
                Parameter("lockstep.enabled", value=lockstep),
                Parameter("disturbance.enabled", value=disturbance_seed is not None),
                Parameter("disturbance.seed", value=int(disturbance_seed or 0))]))

    def add(self, node: Node) -> Node:
        """Spin ``node`` (created with ``context=session.context``), in an executor of its own."""
        self.nodes.append(node)
        self._spin.add(node)
        return node

    # -- episodes -------------------------------------------------------------------------------
    def _on_status(self, msg) -> None:
        with self._status_lock:
            self._status = decode_episode_status(msg)

    @property
    def status(self) -> EpisodeStatus | None:
        """The latest episode status the sim published."""
        with self._status_lock:
            return self._status

    def now_ns(self) -> int:
        """Sim time (the probe follows /clock)."""
        return self.probe.get_clock().now().nanoseconds

    def reset(self, task: str, seed: int, timeout: float = 60.0) -> EpisodeStatus:
        """Start a new episode of ``task`` with ``seed``; returns its first status."""
        wait_for(lambda: self._reset.service_is_ready() and self._params.services_are_ready(),
                 timeout, f"the sim's {SERVICES['sim/reset'].name} and parameter services")
        wait_for(lambda: self.status is not None, timeout, "the sim's first episode status")
        previous = self.status
        results = call(self._params.set_parameters(
            [Parameter("task", value=task), Parameter("seed", value=int(seed))]), timeout,
            "setting the sim's task and seed").results
        if not all(r.successful for r in results):
            raise RuntimeError(f"the sim refused task {task!r} seed {seed}: "
                               f"{[r.reason for r in results]}")
        request = contract.service_class(SERVICES["sim/reset"].srv_type).Request()
        response = call(self._reset.call_async(request), timeout, "/sim/reset")
        if not response.success:
            raise RuntimeError(response.message)

        def fresh() -> bool:
            # The new episode's status: a new start, or (lockstep: the sim may stand still, so
            # resets can fall on the same sim time) the reset's own status, stamped at its start.
            s = self.status
            return (s is not None and s.task == task and s.seed == seed and
                    (previous is None or s.episode_start_ns != previous.episode_start_ns or
                     s.stamp_ns == s.episode_start_ns >= previous.stamp_ns))
        wait_for(fresh, timeout, f"the episode status of {task} seed {seed}")
        return self.status

    def wait_sim_time(self, until_ns: int, timeout: float) -> None:
        wait_for(lambda: self.now_ns() >= until_ns, timeout,
                 f"sim time {until_ns / 1e9:.2f} s (at {self.now_ns() / 1e9:.2f} s)")

    def close(self) -> None:
        """Stop the sim loop, the executor, every node and the context."""
        if self.sim is not None:
            self.sim.runner.stop()
        self._spin.stop()                 # joins the spinners and drains their callbacks
        for node in reversed(self.nodes):
            node.destroy_node()
        self.context.try_shutdown()

    def __enter__(self) -> "SimSession":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
