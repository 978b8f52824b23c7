"""The recorder's own MCAP metadata records: what the episode was, and what was lost.

* ``star_episode``: task, instruction, operator, outcome (``recording`` while the file is
  open, then ``success`` / ``failed`` / ``recovered``), why it ended, start and stop times.
* ``star_recorder``: per topic, a JSON object of counters (received, written, dropped in the
  recorder's queue, dropped by a write error, DDS sequence gaps, lost in a crash, complete);
  written at every flush while recording (so a crash keeps the last known counts) and at the end.
* ``star_topics``: contract key -> the topic name it was recorded under (written at episode
  start), so an episode recorded with remapped topics still exports.

A file may hold a record name more than once (the first written at episode start, so a crash
keeps it); the last one is authoritative, as for rosbag2's own ``rosbag2`` record.
"""
from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass

EPISODE_RECORD = "star_episode"
STATS_RECORD = "star_recorder"
TOPICS_RECORD = "star_topics"

OUTCOME_RECORDING = "recording"
OUTCOME_SUCCESS = "success"
OUTCOME_FAILED = "failed"
OUTCOME_RECOVERED = "recovered"


@dataclass(frozen=True)
class EpisodeInfo:
    """Who recorded what: set from the node's parameters and /star/instruction."""

    task: str = ""
    instruction: str = ""
    operator: str = ""


@dataclass
class TopicCounters:
    """Messages of one topic during one episode, by fate.

    Every message the recorder received is accounted for: ``received == written +
    lost_in_recorder`` (:meth:`unaccounted` is 0) on every path (stop, discard, write error, and
    a crash sealed by ``star-recover``). DDS gaps are messages that never arrived, outside it.
    """

    received: int = 0             # delivered by DDS to the recorder while recording
    written: int = 0              # in the file
    dropped_queue_full: int = 0   # the writer thread fell behind and the bounded queue was full
    dropped_write_error: int = 0  # queued, or written to a chunk the disk never got, when a
    #                               write error ended the episode
    dds_gaps: int = 0             # publisher sequence numbers that never arrived (one publisher)
    lost_in_crash: int = 0        # recovered file: received by the last counters record, not in it
    complete: bool = True         # False after a crash: what arrived after the recorder's last
    #                               counters record (its last flush) is not counted

    @property
    def lost_in_recorder(self) -> int:
        """Received but not in the file."""
        return self.dropped_queue_full + self.dropped_write_error + self.lost_in_crash

    @property
    def dropped(self) -> int:
        return self.lost_in_recorder + self.dds_gaps

    def unaccounted(self) -> int:
        """Messages received whose fate is not counted (0 unless there is a bug)."""
        return self.received - self.written - self.lost_in_recorder


def recovered_counters(last: TopicCounters | None, kept: int) -> TopicCounters:
    """A crashed episode's counters of one topic, from the last counters record the recorder
    wrote (at its last flush; None: it wrote none) and the ``kept`` messages the sealed file
    holds. Drops up to that record are known; messages it counted as received that are not in
    the file were lost in the crash; what came after it is unknown (``complete`` False)."""
    last = last or TopicCounters()
    lost = max(0, last.received - last.dropped_queue_full - last.dropped_write_error - kept)
    counters = TopicCounters(written=kept, dropped_queue_full=last.dropped_queue_full,
                             dropped_write_error=last.dropped_write_error,
                             dds_gaps=last.dds_gaps, lost_in_crash=lost, complete=False)
    counters.received = kept + counters.lost_in_recorder
    return counters


def episode_record(name: str, info: EpisodeInfo, outcome: str, *, reason: str = "",
                   start_ns: int, stop_ns: int | None = None) -> dict[str, str]:
    """The ``star_episode`` record's key/value map."""
    return {"episode": name, "task": info.task, "instruction": info.instruction,
            "operator": info.operator, "outcome": outcome, "reason": reason,
            "start_time_ns": str(int(start_ns)),
            "stop_time_ns": "" if stop_ns is None else str(int(stop_ns))}


def stats_record(counters: Mapping[str, TopicCounters]) -> dict[str, str]:
    """The ``star_recorder`` record: ``{topic: json counters}`` plus the total dropped."""
    record = {topic: json.dumps(asdict(c), sort_keys=True) for topic, c in counters.items()}
    record["total_dropped"] = str(sum(c.dropped for c in counters.values()))
    return record


def parse_stats_record(record: Mapping[str, str]) -> dict[str, TopicCounters]:
    """Counters per topic from a ``star_recorder`` record."""
    return {topic: TopicCounters(**json.loads(value)) for topic, value in record.items()
            if topic != "total_dropped"}


def last_record(records: Iterable[tuple[str, Mapping[str, str]]], name: str) -> dict[str, str] | None:
    """The last metadata record called ``name`` among ``(name, data)`` pairs, or None."""
    found = None
    for record_name, data in records:
        if record_name == name:
            found = dict(data)
    return found
