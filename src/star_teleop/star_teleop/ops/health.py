"""Health of the contract topics from what a listener saw in a window: present (publishers),
rate against the contract's, age of the newest header stamp, and which clock it is stamped on.

The node shell (``star-ops health``) subscribes to every contract topic with the contract's
QoS, counts messages and keeps each topic's newest header stamp (read from the serialized
bytes, :func:`star_teleop.recording.clock_check.header_stamp_ns`); :func:`assess` turns that
into one row per topic. A topic is ``missing`` without a publisher, ``silent`` with one but no
message, ``slow`` below ``slow_fraction`` of its contract rate, ``stale`` when its newest
stamp is older than ``max_age_s``, ``clock`` when it is stamped on another clock than the
listener's (sim time next to wall time), else ``ok``.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..recording.clock_check import clock_name, stamp_clock


@dataclass
class Observed:
    """What the listener saw of one topic during the window."""

    publishers: int = 0
    count: int = 0
    newest_stamp_ns: int | None = None       # None: headerless type or no message


@dataclass(frozen=True)
class TopicHealth:
    key: str
    name: str
    publishers: int
    count: int
    rate_hz: float
    expected_hz: float | None
    age_s: float | None
    clock: str | None
    status: str

    def row(self) -> str:
        expected = f"{self.expected_hz:g}" if self.expected_hz else "-"
        age = f"{self.age_s:.3f}" if self.age_s is not None else "-"
        return (f"{self.status:<8} {self.name:<36} pubs {self.publishers:<2} "
                f"{self.rate_hz:7.1f} Hz (contract {expected:>5})  age {age:>8} s  "
                f"{self.clock or '-'}")


def assess(observed: Mapping[str, tuple[str, float | None, Observed]], window_s: float,
           now_ns: int, uses_sim_time: bool, *, slow_fraction: float = 0.8,
           max_age_s: float = 1.0, max_clock_offset_s: float = 300.0) -> list[TopicHealth]:
    """One :class:`TopicHealth` per contract key (``key -> (topic name, contract rate,
    Observed)``), in the given order."""
    mine = clock_name(uses_sim_time)
    rows = []
    for key, (name, expected, seen) in observed.items():
        rate = seen.count / window_s if window_s > 0 else 0.0
        age = clock = None
        if seen.newest_stamp_ns is not None:
            age = (now_ns - seen.newest_stamp_ns) / 1e9
            clock = (mine if abs(age) <= max_clock_offset_s
                     else stamp_clock(seen.newest_stamp_ns))
        if seen.publishers == 0:
            status = "missing"
        elif seen.count == 0:
            status = "silent"
        elif clock is not None and clock != mine:
            status = "clock"
        elif expected and rate < slow_fraction * expected:
            status = "slow"
        elif age is not None and age > max_age_s:
            status = "stale"
        else:
            status = "ok"
        rows.append(TopicHealth(key, name, seen.publishers, seen.count, rate, expected, age,
                                clock, status))
    return rows


def summary_line(rows: list[TopicHealth], uses_sim_time: bool) -> str:
    """How many topics are ok, and which are not."""
    bad = [f"{r.name} {r.status}" for r in rows if r.status != "ok"]
    head = f"{len(rows) - len(bad)} of {len(rows)} topics ok (listener on {clock_name(uses_sim_time)})"
    return head + (": " + ", ".join(bad) if bad else "")
