"""The sim's side of lockstep evaluation: may the next physics step be taken?

In lockstep the sim never outruns the policy node. The policy publishes permits
(``star_msgs_py.lockstep_codec.Permit``): for the current episode (its ``epoch_ns``, the
episode start) the sim may take every step that starts before ``until_ns``, once the commands
the permit lists (contract key -> stamp) have arrived and been applied. So a command stamped
for a tick is applied before the first step that starts at or after the tick, whatever the
CPU. A reset starts a new epoch: older permits no longer count, and the sim stands at the
episode start until the policy permits more. Each gate draws a random ``session`` id that its
holds carry and a permit must echo: a restarted sim begins again at time 0, and the latched
permit of the process before it is not its own.

A policy that disappears must not freeze the sim: after ``timeout_s`` of wall time without
a new permit the gate warns once and lets the sim run free, until the next permit or reset.
No ROS here: the node feeds permits and command stamps in, the runner asks :meth:`may_step`.
"""
from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable

from star_msgs_py.lockstep_codec import Permit


class LockstepGate:
    """Thread-safe: permits and commands come from the executor, the runner waits here."""

    def __init__(self, timeout_s: float, warn: Callable[[str], None]):
        self.timeout_s = float(timeout_s)
        self.warn = warn
        self.session = secrets.randbits(62)
        self.epoch_ns = 0
        self.timeouts = 0               # how often the sim gave up waiting and ran free
        self.stale_permits = 0          # permits of an earlier episode, ignored
        self._permit: Permit | None = None
        self._received: dict[str, int] = {}
        self._free = False
        self._since = time.monotonic()  # wall time of the last permit (or epoch start)
        self._cond = threading.Condition()

    def start_epoch(self, epoch_ns: int) -> None:
        """A new episode begins at ``epoch_ns``: stand there until a permit for it arrives."""
        with self._cond:
            self.epoch_ns, self._permit, self._free = int(epoch_ns), None, False
            self._since = time.monotonic()
            self._cond.notify_all()

    def offer(self, permit: Permit) -> None:
        """A permit from the policy; one for another episode or sim process is ignored."""
        with self._cond:
            if permit.session != self.session or permit.epoch_ns != self.epoch_ns:
                self.stale_permits += 1
                return
            if self._permit is None or permit.until_ns >= self._permit.until_ns:
                self._permit = permit
            self._free, self._since = False, time.monotonic()
            self._cond.notify_all()

    def command_arrived(self, key: str, stamp_ns: int) -> None:
        """A command on ``key`` stamped ``stamp_ns`` has been applied."""
        with self._cond:
            self._received[key] = max(self._received.get(key, -1), int(stamp_ns))
            self._cond.notify_all()

    def wake(self) -> None:
        """Something else needs the waiting runner (a request, a stop)."""
        with self._cond:
            self._cond.notify_all()

    def _allowed(self, time_ns: int) -> bool:
        p = self._permit
        return self._free or (p is not None and time_ns < p.until_ns and all(
            self._received.get(k, -1) >= s for k, s in p.commands.items()))

    def may_step(self, time_ns: int) -> bool:
        """Whether the step starting at ``time_ns`` may be taken now."""
        with self._cond:
            return self._allowed(time_ns)

    def wait(self, time_ns: int, max_wait_s: float = 0.1) -> bool:
        """Wait up to ``max_wait_s`` (or until woken) for the step at ``time_ns`` to be allowed;
        after ``timeout_s`` without a permit, warn once and run free. Returns may_step."""
        with self._cond:
            if not self._allowed(time_ns):
                self._cond.wait(max_wait_s)
            if not self._allowed(time_ns) and time.monotonic() - self._since > self.timeout_s:
                self._free = True
                self.timeouts += 1
                self.warn(f"lockstep: no permit from the policy node for {self.timeout_s:g} s "
                          f"(sim time {time_ns / 1e9:.3f} s); is it running? The sim runs free "
                          "until the next permit or reset: this episode is no longer lockstep")
            return self._allowed(time_ns)
