"""The policy node's lockstep plumbing (``lockstep.enabled``): follows the sim's holds on
``lockstep/hold``, runs :class:`~star_policy.control.lockstep.LockstepScheduler` and publishes
its commands (stamped with their tick) and permits on ``lockstep/permit``.

Instead of the node's 30 Hz timer, ticks are processed as the sim reaches them; every event
that may let the schedule move on (a hold, an observation, a finished chunk, enabling, and a
0.5 s wall-clock check that gives up on samples that never come) calls :meth:`advance`.
"""
from __future__ import annotations

import threading

import rclpy.clock

from star_msgs_py import contract
from star_msgs_py.contract import SIDES
from star_msgs_py.errors import ContractError
from star_msgs_py.lockstep_codec import decode_hold, encode_permit
from star_msgs_py.qos import qos_for
from star_msgs_py.runtime import contract_publisher, topic_parameter

from .control.lockstep import LockstepScheduler
from .control.observations import Snapshot


class LockstepLink:
    """Owned by a PolicyNode whose settings enable lockstep."""

    def __init__(self, node) -> None:
        s = node.settings
        self.node = node
        keys = tuple(k for side in SIDES
                     for k in (f"{side}_arm/ee_command", f"{side}_hand/joint_command"))
        self.scheduler = LockstepScheduler(node.controller, s.rate_hz, s.lockstep.latency_s, keys,
                                           s.lockstep.timeout_s)
        self._permits = contract_publisher(node, "lockstep/permit")
        spec = contract.topic("lockstep/hold")
        node.create_subscription(contract.message_class(spec.msg_type),
                                 topic_parameter(node, "lockstep/hold"), self._on_hold,
                                 qos_for(spec))
        node.create_timer(0.5, self.advance,
                          clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
        self._lock = threading.Lock()      # one advance at a time: permits go out in order

    def _on_hold(self, msg) -> None:
        try:
            hold = decode_hold(msg)
        except ContractError as exc:
            self.node._warn("bad lockstep/hold", f"lockstep hold rejected: {exc}")
            return
        self.scheduler.follow(hold)
        self.advance()

    def set_enabled(self, enabled: bool) -> None:
        self.scheduler.set_enabled(enabled)
        self.advance()

    def chunk_done(self, snapshot: Snapshot) -> None:
        """Called by the inference worker after each chunk."""
        self.scheduler.chunk_done(snapshot)
        self.advance()

    def advance(self) -> None:
        node = self.node
        with self._lock:
            progress = self.scheduler.advance()
            if progress.late:
                node._warn("lockstep late", "lockstep: announced samples never arrived, going on "
                           f"without them (this trial is no longer exact): {progress.late}")
            if progress.problems and not all(p.endswith("nothing received")
                                             for p in progress.problems):
                node._warn("observation", "no chunk without a complete observation: "
                           + "; ".join(progress.problems))
            for stamp_ns, tick in progress.ticks:
                if tick.hold is not None and tick.hold != "disabled":
                    node._warn("hold: " + tick.hold.split(":")[0],
                               f"holding the last command: {tick.hold}")
                if tick.command is not None:
                    node._publish(tick.command, stamp_ns)
            if progress.request is not None:
                if progress.first_of_epoch:
                    node._chunks = 0          # noise seeds count from each episode's start
                node.worker.submit(progress.request,
                                   self.scheduler.chunk_delivered_ns(progress.request))
            if progress.permit is not None:
                self._permits.publish(encode_permit(progress.permit))
