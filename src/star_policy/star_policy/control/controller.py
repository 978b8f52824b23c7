"""The policy node's decisions, without ROS: when to ask for a chunk, what to command each tick.

:class:`PolicyController` ties an :class:`ObservationCache`, an :class:`ActionChunker` and a
:class:`StepLimiter` together. The inference worker asks :meth:`request` for a snapshot when a
chunk is wanted, runs the model, and hands the chunk of targets to :meth:`deliver`, which refuses
bad ones and queues good ones (``vectors.as_targets``: unit quaternions),
anchored at the observation's time (``Snapshot.observed_ns``: its camera frames). The
node's timer calls :meth:`tick` at the control rate. Holding means repeating the last command
sent (nothing is sent before the first one); every hold and refusal has a reason the node logs
(throttled) and counts.
"""
from __future__ import annotations

import threading
from collections import Counter, deque
from dataclasses import dataclass

import numpy as np

from star_msgs_py.vectors import as_targets

from .chunking import ActionChunker
from .observations import ObservationCache, Snapshot
from .safety import SafetyLimits, StepLimiter, chunk_problem


@dataclass
class ChunkTiming:
    """When one chunk's observation was stamped, taken, answered and first acted on (node ns)."""

    newest_sample_ns: int
    snapshot_ns: int
    delivered_ns: int
    first_command_ns: int | None = None


@dataclass(frozen=True)
class Tick:
    """What to do at one control tick: ``command`` (64,) absolute or None (send nothing);
    ``hold`` names why the last command is repeated instead of a new one (None: a new one)."""

    command: np.ndarray | None
    hold: str | None = None
    limited: bool = False


class PolicyController:
    """Observation cache + chunking + safety; thread-safe between the worker and the timer."""

    def __init__(self, cache: ObservationCache, chunker: ActionChunker, limits: SafetyLimits,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None):
        self.cache, self.chunker, self.limits = cache, chunker, limits
        self.limiter = StepLimiter(limits, bounds)
        self.enabled = True
        self.latency_ns = 0.0           # running estimate of observation -> chunk (node time)
        self.counts: Counter[str] = Counter()
        self.timings: deque[ChunkTiming] = deque(maxlen=1000)
        self._lock = threading.Lock()
        self._sent: np.ndarray | None = None
        self._unsent: ChunkTiming | None = None     # the newest chunk, before its first command
        self._retry_ns = 0                          # after a refusal: no new try before this
        self._source_problem: str | None = None     # the model is unreachable (remote server)

    def reset(self, now_ns: int, *, enabled: bool = True) -> None:
        """Start afresh: no chunks, no last command, only observations stamped from ``now_ns``."""
        with self._lock:
            self.enabled = enabled
            self.chunker.clear()
            self.limiter.reset(None)
            self._retry_ns = 0
            self._sent = self._unsent = None
            self.cache.clear(now_ns)

    def set_source_problem(self, problem: str | None) -> None:
        """The model cannot be reached (``problem``: why; None: it answers again). Until it
        answers, every tick holds like for a stale stream, and the chunks computed before are
        dropped, so none is played again once it is back."""
        with self._lock:
            if problem is not None:
                self.chunker.clear()
                self._unsent = None
            self._source_problem = problem

    # -- worker side ----------------------------------------------------------------------------
    def request(self, now_ns: int) -> Snapshot | list[str] | None:
        """A snapshot to infer from when a chunk is wanted; the problems when one is wanted but
        the observation is incomplete or stale; None when no chunk is wanted."""
        with self._lock:
            if (not self.enabled or now_ns < self._retry_ns
                    or not self.chunker.wants_chunk(now_ns, self.latency_ns)):
                return None
        return self.cache.snapshot(now_ns)

    def rtc_guide(self, snapshot: Snapshot) -> tuple[np.ndarray, int, int] | None:
        """Real-time chunking for the chunk about to be computed from ``snapshot``: the
        executing chunk's absolute actions at its steps, frozen and overlapping step counts
        (:meth:`ActionChunker.guide_for`; the delay from the measured latency)."""
        with self._lock:
            guide = self.chunker.guide_for(snapshot.observed_ns, snapshot.time_ns + self.latency_ns)
            if guide is not None:
                self.counts["rtc_guided"] += 1
            return guide

    def deliver(self, chunk: np.ndarray, snapshot: Snapshot, done_ns: int) -> str | None:
        """Accept a chunk computed from ``snapshot`` (finished at ``done_ns``); returns why it
        was refused, or None."""
        problem = chunk_problem(chunk, snapshot.state, self.limits)
        with self._lock:
            if snapshot.generation != self.cache.generation or not self.enabled:
                self.counts["discarded_after_reset"] += 1
                return "the policy was reset while this chunk was computed"
            if problem is not None:
                self._refused(done_ns)
                return problem
            latency = float(done_ns - snapshot.time_ns)
            self.latency_ns = (0.8 * self.latency_ns + 0.2 * latency if self.counts["chunks"]
                               else latency)
            self.counts["chunks"] += 1
            self.chunker.add(as_targets(chunk), snapshot.observed_ns, int(done_ns))
            newest = max(t for k, t in snapshot.stamps_ns.items() if k != "instruction")
            self._unsent = ChunkTiming(newest, snapshot.time_ns, int(done_ns))
            self.timings.append(self._unsent)
            if self.limiter.last is None and self._sent is None:
                self.limiter.reset(snapshot.state)     # first command: from the measured state
        return None

    def refuse(self, now_ns: int) -> None:
        """The worker could not produce a chunk (e.g. the model raised)."""
        with self._lock:
            self._refused(now_ns)

    def _refused(self, now_ns: int) -> None:
        """Count a refusal; the next try waits one control period (no back-to-back retries
        of a model that keeps failing)."""
        self.counts["refused_chunks"] += 1
        self._retry_ns = int(now_ns + self.chunker.period_ns)

    # -- timer side -----------------------------------------------------------------------------
    def tick(self, now_ns: int) -> Tick:
        with self._lock:
            if not self.enabled:
                return Tick(None, "disabled")
            stale = self.cache.problems(now_ns)
            source = self._source_problem
            target = None if stale or source else self.chunker.command(now_ns)
            if target is None:
                self.counts["held_ticks"] += 1
                reason = (source or ("stale or missing observation: " + "; ".join(stale) if stale
                                     else "no action chunk covers this tick yet"))
                return Tick(None if self._sent is None else self._sent.copy(), reason)
            command, limited = self.limiter.limit(target)
            self.counts["limited_ticks"] += int(limited)
            self.counts["commands"] += 1
            self._sent = command
            if self._unsent is not None and now_ns >= self._unsent.delivered_ns:
                self._unsent.first_command_ns, self._unsent = now_ns, None
            return Tick(command.copy(), None, limited)
