"""The policy's side of lockstep evaluation: tick on the episode's grid, only where the sim is.

In lockstep the sim stands still wherever the policy's permit ends and announces it
(``SimHold``: its time and the stamp of every sample it published). The policy processes the
control ticks ``T_k = epoch + round(k / rate)`` of the episode in order, each one only once the
sim stands at or past it and every announced sample has arrived, so a tick always sees exactly
the samples published up to the step at which it falls:

* a chunk is requested at a tick (the controller's replanning rule, with the fixed
  ``latency_ns`` in place of a measured one) from that tick's snapshot, anchored at the tick;
* it counts as delivered ``latency_ns`` later (the target computer's latency): ticks before
  that use the previous chunk even if the model finished early here (the chunk is stored with
  that availability time, and no new request is decided before it), the first tick at or
  after it waits until the model is done, however long that takes here;
* the permit is the next unprocessed tick, and while a chunk is in flight at most its request
  tick + ``latency_ns``; it lists the commands published (stamp per contract key) so the sim
  applies them before it steps on.

So where physics stands when each command and each observation happens depends only on the
episode, the checkpoint and the noise seed, never on the CPU. No ROS here: the node turns
holds into :meth:`follow`, applies :class:`Progress` (publish commands, submit the snapshot,
publish the permit) and reports finished chunks to :meth:`chunk_done`.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from star_msgs_py.lockstep_codec import Permit, SimHold

from .controller import PolicyController, Tick
from .observations import INSTRUCTION, Snapshot


@dataclass
class Progress:
    """What the node must do after :meth:`LockstepScheduler.advance`, in this order."""

    ticks: list[tuple[int, Tick]] = field(default_factory=list)   # (tick ns, what to send)
    request: Snapshot | None = None     # submit to the worker (done at request time + latency)
    first_of_epoch: bool = False        # the request is the episode's first chunk
    problems: list[str] = field(default_factory=list)   # why no chunk could be requested
    permit: Permit | None = None        # publish (None: unchanged)
    late: list[str] = field(default_factory=list)       # announced samples given up on


class LockstepScheduler:
    """Ticks, chunk requests and permits of one policy node; thread-safe."""

    def __init__(self, controller: PolicyController, rate_hz: float, latency_s: float,
                 command_keys: tuple[str, ...], sample_timeout_s: float = 30.0):
        if latency_s < 0:
            raise ValueError(f"lockstep latency must be >= 0 s, got {latency_s}")
        self.controller = controller
        self.period_ns = 1e9 / rate_hz
        self.latency_ns = int(round(latency_s * 1e9))
        self.command_keys = command_keys
        self.sample_timeout_s = sample_timeout_s
        controller.latency_ns = float(self.latency_ns)
        self.enabled = controller.enabled
        self.hold: SimHold | None = None
        self.episode: tuple[int, int] | None = None   # SimHold.episode being followed
        self._k = 0                          # next tick index
        self._decided = False                # tick k's chunk request is decided
        self._flight: list | None = None     # [snapshot, request tick ns, computed here]
        self._stale: Snapshot | None = None  # a chunk of an earlier episode still computing
        self._chunks = 0                     # chunks requested in this episode
        self._not_before = 0
        self._commands: dict[str, int] = {}
        self._permit: Permit | None = None
        self._waiting_since: float | None = None
        self._lock = threading.Lock()

    @property
    def epoch(self) -> int | None:
        """The followed episode's start (ns)."""
        return None if self.episode is None else self.episode[1]

    def tick_ns(self, k: int) -> int:
        return int(self.epoch + round(k * self.period_ns))

    # -- inputs -----------------------------------------------------------------------------------
    def follow(self, hold: SimHold) -> None:
        """The sim's newest hold; one of a new episode starts the policy afresh there."""
        with self._lock:
            self.hold = hold
            if self.enabled and hold.episode != self.episode:
                self._restart()

    def set_enabled(self, enabled: bool) -> None:
        """Enable (afresh from the sim's newest hold) or disable (no ticks, no permits)."""
        with self._lock:
            self.enabled = enabled
            if enabled and self.hold is not None:
                self._restart()
            else:
                self.controller.reset(self.hold.time_ns + 1 if self.hold else 0, enabled=enabled)
                self.episode = None

    def clock_jumped(self) -> None:
        """The node clock jumped back (a restarted sim may reuse the old epoch's stamps): forget
        the episode and the hold; the next hold starts the policy afresh."""
        with self._lock:
            self.hold, self.episode = None, None
            self.controller.reset(0, enabled=self.enabled)

    def chunk_done(self, snapshot: Snapshot) -> None:
        """The worker finished (delivered, refused or failed) the chunk of ``snapshot``."""
        with self._lock:
            if self._flight is not None and self._flight[0] is snapshot:
                self._flight[2] = True
            if self._stale is snapshot:
                self._stale = None

    def _restart(self) -> None:
        hold = self.hold
        self.controller.reset(hold.time_ns + 1, enabled=True)
        self._not_before = hold.time_ns + 1
        if self._flight is not None and not self._flight[2]:   # let it finish first
            self._stale = self._flight[0]
        self.episode = hold.episode
        self._flight, self._decided, self._chunks = None, False, 0
        self._commands, self._permit, self._waiting_since = {}, None, None
        self._k = 0
        while self.tick_ns(self._k) < hold.time_ns:
            self._k += 1

    # -- the schedule -----------------------------------------------------------------------------
    def _missing(self, hold: SimHold) -> list[str]:
        """Announced samples of this episode that have not arrived (instruction excluded)."""
        have = self.controller.cache.stamps()
        return [k for k, t in hold.stamps.items() if t >= self._not_before and k != INSTRUCTION
                and k in self.controller.cache.keys and have.get(k, -1) < t]

    def advance(self) -> Progress:
        """Process every tick the sim and the samples allow; what to publish and submit."""
        out = Progress()
        with self._lock:
            hold = self.hold
            if not self.enabled or self.episode is None or hold is None \
                    or hold.episode != self.episode:
                return out
            while True:
                t = self.tick_ns(self._k)
                if hold.time_ns < t:
                    break                    # the sim has not reached this tick
                missing = self._missing(hold)
                if missing:
                    now = time.monotonic()
                    self._waiting_since = self._waiting_since or now
                    if now - self._waiting_since < self.sample_timeout_s:
                        break
                    out.late = missing       # never hang: go on with what arrived
                self._waiting_since = None
                flight = self._flight
                if flight is not None and t >= flight[1] + self.latency_ns:
                    if not flight[2]:
                        break                # this tick needs the chunk in flight
                    self._flight = flight = None     # delivered as of this tick
                if not self._decided:
                    if flight is None and self._stale is not None:
                        break                # the previous episode's chunk is still computing
                    wanted = self.controller.request(t) if flight is None else None
                    if isinstance(wanted, Snapshot):
                        out.request, out.first_of_epoch = wanted, self._chunks == 0
                        self._flight = flight = [wanted, t, False]
                        self._chunks += 1
                    elif wanted:
                        out.problems = wanted
                    self._decided = True
                if flight is not None and t >= flight[1] + self.latency_ns:
                    break                    # latency 0: this very tick needs it
                tick = self.controller.tick(t)
                if tick.command is not None:
                    self._commands = dict.fromkeys(self.command_keys, t)
                out.ticks.append((t, tick))
                self._k += 1
                self._decided = False
            until = self.tick_ns(self._k)
            if self._flight is not None and not self._flight[2]:
                until = min(until, self._flight[1] + self.latency_ns)
            permit = Permit(self.episode[0], self.epoch, until, dict(self._commands))
            if permit != self._permit:
                self._permit = out.permit = permit
        return out

    def chunk_delivered_ns(self, snapshot: Snapshot) -> int:
        """The sim time a chunk requested with ``snapshot`` counts as delivered."""
        return snapshot.time_ns + self.latency_ns
