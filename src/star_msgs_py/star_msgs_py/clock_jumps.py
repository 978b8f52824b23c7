"""Clock jumps: a node whose state is stamped in node time starts that state afresh when the
time jumps back, and says so in one log line.

With ``use_sim_time`` the node clock follows ``/clock``; when the sim process restarts, sim
time starts again near 0 and everything a node kept in the old time (the newest chunk's start,
observation stamps, an episode's start) lies in the "future": a policy node repeated its last
command forever. rclpy's clock jump callbacks report such jumps; :func:`watch_clock_jumps`
registers one for backward jumps of any size and for ROS time being switched on or off
(``use_sim_time`` set at run time: the old stamps are then on another clock), and hands the
node a :class:`ClockJump`. Forward jumps are not reported: what a node holds then is merely
old, and every consumer already refuses samples by age. rcl's own timers re-arm themselves on a
backward jump. Only ROS time jumps: the system clock (``use_sim_time`` false) is not watched by
rcl, and the nodes' wall-clock watchdogs use the monotonic clock.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rclpy.clock import ClockChange, JumpHandle, JumpThreshold, TimeJump
from rclpy.duration import Duration

BACKWARD = "backward"
ACTIVATED = "ros time activated"
DEACTIVATED = "ros time deactivated"


@dataclass(frozen=True)
class ClockJump:
    """One jump of a node's clock: ``kind`` (:data:`BACKWARD`, :data:`ACTIVATED`,
    :data:`DEACTIVATED`) and by how much (ns, negative backwards)."""

    kind: str
    delta_ns: int

    def describe(self) -> str:
        if self.kind == BACKWARD:
            return f"the clock jumped back {-self.delta_ns / 1e9:.3f} s (sim restarted?)"
        if self.kind == ACTIVATED:
            return "the clock switched to sim time (/clock)"
        return "the clock switched from sim time to system time"


def classify(clock_change: ClockChange, delta_ns: int) -> ClockJump | None:
    """The :class:`ClockJump` rclpy reported, or None for one no node needs to act on."""
    if clock_change == ClockChange.ROS_TIME_ACTIVATED:
        return ClockJump(ACTIVATED, int(delta_ns))
    if clock_change == ClockChange.ROS_TIME_DEACTIVATED:
        return ClockJump(DEACTIVATED, int(delta_ns))
    if delta_ns < 0:
        return ClockJump(BACKWARD, int(delta_ns))
    return None


def watch_clock_jumps(node, restart: Callable[[ClockJump], str]) -> JumpHandle:
    """Call ``restart(jump)`` after every backward jump or clock switch of ``node``'s clock and
    log one warning, ``<the jump>: <what restart returned>``. Keep the returned handle as long
    as the node lives (dropping it unregisters the callback). ``restart`` runs on the thread
    that took the ``/clock`` message (the node's executor): it must be quick and not block."""

    def on_jump(time_jump: TimeJump) -> None:
        jump = classify(time_jump.clock_change, time_jump.delta.nanoseconds)
        if jump is None:
            return
        done = restart(jump)
        if node.context.ok():
            node.get_logger().warning(f"{jump.describe()}: {done}")

    threshold = JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                              on_clock_change=True)
    return node.get_clock().create_jump_callback(threshold, post_callback=on_jump)
