"""Clock jumps: a node whose state is stamped in node time starts that state afresh when the
time jumps back (the sim restarted), and says so in one log line.

With ``use_sim_time`` the node clock follows ``/clock``; when the sim process restarts, sim
time starts again near 0 and everything a node kept in the old time (the newest chunk's start,
observation stamps, an episode's start, which the restarted sim's first episode may repeat
exactly) lies in the "future" or is mistaken for the new: a policy node repeated its last
command forever, the expert went on with the old episode's plan. :func:`watch_clock_jumps`
hands the node one :class:`ClockJump` per restart, from whichever of three signs shows first:

* rclpy's clock jump callback (registered for backward jumps of any size and for ROS time
  being switched on or off, ``use_sim_time`` set at run time: the old stamps are then on
  another clock). It compares each ``/clock`` message the node's time source takes with the
  one before, so it sees a restart only if the node hears the new sim before the new sim time
  has passed the old: under load, the new sim process starting and being discovered took
  longer than the old sim had run, its time had overtaken the old one when its first message
  arrived, the node's clock moved forward and no callback fired (test_clock_jumps: the expert
  kept its old plan);
* so also a new ``/clock`` publisher (graph polled every 0.5 s of wall time) that replaced
  the one the node followed and whose time did not go back (:data:`NEW_SOURCE`);
* and a sample the node consumes stamped before the previous one of its stream
  (:meth:`ClockWatch.stamp`, :data:`STAMPS`): a restarted sim's data can arrive before its
  first ``/clock`` does.

One restart is reported once: the first backward clock jump out of the old time after a stamp
reported it is the same restart, and a new publisher seen around a reported jump is that
jump's source.
Plain forward jumps are not reported: what a node holds then is merely old, and every consumer
already refuses samples by age. rcl's own timers re-arm themselves on a backward jump. Only ROS
time jumps: the system clock (``use_sim_time`` false) is not watched by rcl, and the nodes'
wall-clock watchdogs use the monotonic clock.
"""
from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.clock import Clock, ClockChange, ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration

BACKWARD = "backward"
ACTIVATED = "ros time activated"
DEACTIVATED = "ros time deactivated"
NEW_SOURCE = "new clock source"
STAMPS = "stamps went back"
CLOCK_TOPIC = "/clock"
POLL_S = 0.5          # how often the /clock publishers are looked up (wall time)


@dataclass(frozen=True)
class ClockJump:
    """One jump of a node's clock: ``kind`` (:data:`BACKWARD`, :data:`NEW_SOURCE`,
    :data:`STAMPS`, :data:`ACTIVATED`, :data:`DEACTIVATED`) and by how much (ns, negative
    backwards); the node's clock read ``now - delta_ns`` in the old time."""

    kind: str
    delta_ns: int
    source: str = ""      # STAMPS: the stream whose stamp went back,
    back_ns: int = 0      # and by how much (the clock itself has not moved: delta_ns 0)

    def describe(self) -> str:
        if self.kind == BACKWARD:
            return f"the clock jumped back {-self.delta_ns / 1e9:.3f} s (sim restarted?)"
        if self.kind == NEW_SOURCE:
            return ("a new /clock publisher replaced the old one, its time ahead of the old "
                    "(sim restarted?)")
        if self.kind == STAMPS:
            return (f"{self.source} stamped {self.back_ns / 1e9:.3f} s before its previous "
                    "sample (sim restarted?)")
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


def watch_clock_jumps(node, restart: Callable[[ClockJump], str]) -> "ClockWatch":
    """Call ``restart(jump)`` once after every restart of ``node``'s time (a backward jump, a
    new clock source, stamps going back) or clock switch, and log one warning, ``<the jump>:
    <what restart returned>``. Keep the returned :class:`ClockWatch` as long as the node lives
    (dropping it unregisters the jump callback) and feed it the stamps the node consumes.
    ``restart`` runs on one of the node's executor threads: it must be quick and not block."""
    return ClockWatch(node, restart)


class ClockWatch:
    """The three signs of a restart of one node's time, reported once per restart."""

    def __init__(self, node, restart: Callable[[ClockJump], str]):
        self._node, self._restart = node, restart
        self._lock = threading.Lock()
        self._last: dict[str, int] = {}          # stream -> newest stamp consumed
        self._reported_at: int | None = None     # node time (old) at a STAMPS report
        self._known: set[tuple] = set()          # /clock publishers followed so far
        self._pending: tuple | None = None       # new publisher: (node time, old time, known)
        self._old_ns = 0                         # node time at a poll with no new publisher
        self._jumped = False                     # a backward jump since the last poll
        self.polls = 0                           # publisher look-ups done (tests wait on it)
        threshold = JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1),
                                  on_clock_change=True)
        self.handle = node.get_clock().create_jump_callback(threshold, post_callback=self._on_jump)
        node.create_timer(POLL_S, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _now(self) -> int:
        return self._node.get_clock().now().nanoseconds

    def _report(self, jump: ClockJump) -> None:
        """Under the lock: every old stamp is forgotten, then the node restarts."""
        self._last.clear()
        self._pending = None
        done = self._restart(jump)
        if self._node.context.ok():
            self._node.get_logger().warning(f"{jump.describe()}: {done}")

    def _on_jump(self, time_jump: TimeJump) -> None:
        jump = classify(time_jump.clock_change, time_jump.delta.nanoseconds)
        if jump is None:
            return
        with self._lock:
            now = self._now()
            before, reported = now - jump.delta_ns, self._reported_at
            self._jumped = True
            self._known |= self._publishers()    # the new source, if the graph has it yet
            if jump.kind == BACKWARD and reported is not None and before >= reported > now:
                self._reported_at = None         # the clock leaves the old time the stamps
                self._pending = None             # left: the restart they reported
                return
            self._reported_at = None
            self._report(jump)

    def stamp(self, stream: str, stamp_ns: int) -> None:
        """A sample of ``stream`` the node consumes: one stamped before the previous sample of
        the stream means the sim restarted (call before using the sample: the restart forgets
        what came before it, the sample is of the new time)."""
        with self._lock:
            last = self._last.get(stream)
            if last is not None and stamp_ns < last:
                self._reported_at = self._now()
                self._jumped = True
                self._report(ClockJump(STAMPS, 0, stream, int(last - stamp_ns)))
            self._last[stream] = stamp_ns

    def _publishers(self) -> set[tuple]:
        try:
            infos = self._node.get_publishers_info_by_topic(CLOCK_TOPIC)
        except Exception:          # the node is being destroyed
            return set()
        return {tuple(info.endpoint_gid) for info in infos}

    def _poll(self) -> None:
        """A /clock publisher not seen before, while the node followed another: if no backward
        jump came with it, one it followed is gone and the node's clock has moved on since (the
        new source publishes, ahead of the old time), the sim restarted unseen by the jump
        callback."""
        with self._lock:
            self.polls += 1
            clock = self._node.get_clock()
            if not clock.ros_time_is_active:     # (activating it is reported as a jump)
                self._known, self._pending, self._jumped = set(), None, False
                return
            now, current, jumped = self._now(), self._publishers(), self._jumped
            self._jumped = False
            if self._reported_at is not None and now > self._reported_at:
                self._reported_at = None         # the old clock went on: not a restart of it
            if current - self._known and self._known and not jumped and self._pending is None:
                self._pending = (now, self._old_ns, frozenset(self._known))
            self._known |= current
            if self._pending is None:
                self._old_ns = now
            elif jumped:
                self._pending = None             # its first message went back: reported
            elif now > self._pending[0] and self._pending[2] - current:
                old = self._pending[1]           # moved on, and an old publisher is gone
                self._reported_at = None
                self._report(ClockJump(NEW_SOURCE, int(now - old)))
                self._old_ns = now
