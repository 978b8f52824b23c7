"""As-of alignment of timestamped streams to a fixed-rate tick grid (pure numpy).

Frame k uses, from every stream, the latest sample stamped at or before tick k (never a later
one: no future leakage), provided it is at most the stream's max age old; otherwise the
episode has a gap and alignment fails loudly, naming the stream, the tick and the age.

The grid's phase sits half a period after the common phase of the streams that set it (the
observation streams at the tick rate, ``Stream.sets_phase``). A stream's stamps jitter around
its nominal times (the sim stamps a sample at the end of the physics step it falls in, up to
2 ms late; a camera driver by its exposure); a tick placed on those times would take the
fresh sample at one tick and, when the next one comes a step late, the previous sample again
at the next: duplicated and skipped frames. Half a period away, each tick takes each sample
exactly once as long as the jitter stays under half a period.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


class GapError(ValueError):
    """A stream has no sample young enough for some tick (or none at all)."""


@dataclass(frozen=True)
class Stream:
    """One stream's sample stamps (ns, in file order) and how old its as-of sample may be."""

    key: str
    stamps_ns: np.ndarray
    max_age_ns: float
    bounds_range: bool = True  # its first/last samples bound the tick range (not for latched)
    sets_phase: bool = False   # a stream at the tick rate whose sample times the ticks avoid


def common_phase_ns(stamps: np.ndarray, period_ns: float) -> int | None:
    """A time (ns) at the phase that ``stamps`` share modulo ``period_ns`` (their circular
    mean), within half a period of the first stamp; None when they share none (mean resultant
    length under 0.5: unsynchronized cameras, or a stream at another rate)."""
    stamps = np.asarray(stamps, dtype=np.int64)
    if not len(stamps):
        return None
    reference = int(stamps[0])              # offsets stay small: ns since epoch lose precision
    angles = 2 * np.pi * np.mod((stamps - reference).astype(np.float64), period_ns) / period_ns
    mean = np.exp(1j * angles).mean()
    if abs(mean) < 0.5:
        return None
    return reference + int(round(np.angle(mean) / (2 * np.pi) * period_ns))


def tick_times(streams: Mapping[str, Stream], rate_hz: float) -> np.ndarray:
    """Ticks at ``rate_hz`` from the last stream start to the last sample of any stream; when
    the ``sets_phase`` streams share a phase, the first tick is the first time at or after the
    last stream start that lies half a period past that phase."""
    bounding = [s for s in streams.values() if s.bounds_range]
    empty = [s.key for s in streams.values() if len(s.stamps_ns) == 0]
    if empty:
        raise GapError(f"no samples at all on {empty}")
    if not bounding:
        raise GapError("no stream bounds the tick range")
    start = max(int(s.stamps_ns.min()) for s in bounding)
    end = max(int(s.stamps_ns.max()) for s in bounding)
    if end < start:
        raise GapError("the streams do not overlap in time")
    period = 1e9 / rate_hz
    phased = [s.stamps_ns for s in streams.values() if s.sets_phase and len(s.stamps_ns)]
    phase = common_phase_ns(np.concatenate(phased), period) if phased else None
    if phase is not None:               # the first time past start half a period off the phase
        start = phase + int(np.ceil(period / 2 + np.ceil((start - phase - period / 2) / period)
                                    * period))
        if start > end:
            raise GapError("the streams overlap for less than half a tick")
    count = int(np.floor((end - start) * rate_hz / 1e9)) + 1
    return start + np.round(np.arange(count) * period).astype(np.int64)


def as_of(stream: Stream, ticks: np.ndarray) -> np.ndarray:
    """Index (into ``stream.stamps_ns``) of the sample each tick uses; raises GapError on a gap.

    Among samples with equal stamps the one later in file order wins.
    """
    stamps = np.asarray(stream.stamps_ns, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    sorted_stamps = stamps[order]
    position = np.searchsorted(sorted_stamps, ticks, side="right") - 1
    missing = position < 0
    if missing.any():
        first = int(np.argmax(missing))
        raise GapError(f"{stream.key}: no sample at or before tick {first} "
                       f"(t = {ticks[first]} ns); its first sample is at {sorted_stamps[0]} ns")
    chosen = order[position]
    age = ticks - stamps[chosen]
    stale = age > stream.max_age_ns
    if stale.any():
        first = int(np.argmax(stale))
        raise GapError(
            f"{stream.key}: gap at tick {first} (t = {(ticks[first] - ticks[0]) / 1e9:.3f} s into "
            f"the episode): the latest sample is {age[first] / 1e6:.1f} ms old, max age is "
            f"{stream.max_age_ns / 1e6:.1f} ms ({int(stale.sum())} of {len(ticks)} ticks affected)")
    return chosen


def align(streams: Mapping[str, Stream], rate_hz: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(ticks, {stream key: sample index per tick})`` for the whole episode."""
    ticks = tick_times(streams, rate_hz)
    return ticks, {key: as_of(stream, ticks) for key, stream in streams.items()}
