"""The recorder core: episodes of serialized messages, handed through a bounded queue to a
writer thread, with every lost message counted.

``offer`` runs on the executor thread and only parses the header stamp out of the CDR bytes
and appends to the queue; the writer thread owns the MCAP file, flushes a chunk at least every
``flush_period_s`` (so a ``kill -9`` loses at most about that much) followed by the counters so
far (``star-recover`` keeps them), and on a write error (full disk, I/O error) ends the episode:
it counts what was still queued, and what it had written to chunks the disk never got, as
dropped, seals a readable file and reports why. Every received message is counted as written
or dropped on every path (``TopicCounters.unaccounted``). No ROS import: the node shell passes
bytes and nanoseconds on one clock (the node's).
"""
from __future__ import annotations

import re
import shutil
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

from . import rosbag2_format as rb
from .episode_metadata import (EPISODE_RECORD, OUTCOME_FAILED, OUTCOME_RECORDING,
                               OUTCOME_SUCCESS, STATS_RECORD, TOPICS_RECORD, EpisodeInfo,
                               TopicCounters, episode_record, stats_record)
from .episode_writer import (EpisodeWriter, RecordedTopic, bag_file_name, fsync_directory,
                             write_bag_metadata_file)
from .recover import seal
from .settings import RecorderSettings

MB = 1 << 20


class EpisodeError(RuntimeError):
    """An episode request that cannot be honoured (already recording, no episode, no disk...)."""


@dataclass
class EpisodeResult:
    """How an episode ended."""

    name: str
    path: Path
    outcome: str
    reason: str
    counters: dict[str, TopicCounters]
    duration_s: float
    readable: bool = True
    deleted: bool = False

    @property
    def written(self) -> int:
        return sum(c.written for c in self.counters.values())

    @property
    def dropped(self) -> int:
        return sum(c.dropped for c in self.counters.values())

    def summary(self) -> str:
        lost = {t: c.dropped for t, c in self.counters.items() if c.dropped}
        where = "deleted" if self.deleted else str(self.path)
        text = (f"episode {self.name} {self.outcome}: {self.written} messages in "
                f"{self.duration_s:.1f} s, {self.dropped} dropped{f' {lost}' if lost else ''} "
                f"-> {where}")
        if self.reason:
            text += f" ({self.reason})"
        if not self.readable:
            text += f"; the file is unfinished: run `star-recover {self.path.parent}`"
        return text


@dataclass
class _Queued:
    topic_index: int
    log_ns: int
    publish_ns: int
    data: bytes
    sequence: int


@dataclass
class _Episode:
    name: str
    path: Path
    info: EpisodeInfo
    start_ns: int
    writer: EpisodeWriter
    counters: list[TopicCounters]
    queue: deque = field(default_factory=deque)
    queued_bytes: int = 0
    last_sequence: dict[int, int] = field(default_factory=dict)
    last_log_ns: int | None = None      # newest receive time offered (the episode's clock)
    stopping: bool = False
    discard: bool = False
    stop_ns: int | None = None
    outcome: str = OUTCOME_SUCCESS      # how a stop seals the file
    reason: str = ""
    result: EpisodeResult | None = None
    thread: threading.Thread | None = None
    started_monotonic: float = field(default_factory=time.monotonic)


def episode_name(prefix: str, now: datetime | None = None) -> str:
    """``<prefix>_<UTC yyyymmddThhmmssZ>``, with the prefix reduced to filename-safe characters."""
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    safe = re.sub(r"[^A-Za-z0-9_-]+", "_", prefix).strip("_") or "episode"
    return f"{safe}_{stamp}"


class EpisodeRecorder:
    """Records episodes of the given topics (indexed as in ``topics``) to MCAP files."""

    def __init__(self, topics: Sequence[RecordedTopic], settings: RecorderSettings, *,
                 on_episode_end: Callable[[EpisodeResult], None] | None = None) -> None:
        self.topics = list(topics)
        self.settings = settings
        self._on_episode_end = on_episode_end
        self._cond = threading.Condition()
        self._episode: _Episode | None = None
        self._latched: dict[int, _Queued] = {}
        self._offered_qos: dict[int, list[dict]] = {}
        self._publisher_counts: dict[int, int] = {}
        self._max_queue_bytes = int(settings.queue_max_mb * MB)
        self.last_result: EpisodeResult | None = None

    # -- called by the node shell -----------------------------------------------------------
    @property
    def recording(self) -> str | None:
        """Name of the episode being recorded, or None."""
        with self._cond:
            ep = self._episode
            return ep.name if ep is not None and not ep.stopping else None

    def progress(self) -> dict[str, TopicCounters] | None:
        """A snapshot of the running episode's counters per topic, or None when idle."""
        with self._cond:
            ep = self._episode
            if ep is None:
                return None
            return {t.name: replace(c) for t, c in zip(self.topics, ep.counters)}

    def set_topic_graph(self, topic_index: int, offered_qos: Sequence[Mapping],
                        publisher_count: int) -> None:
        """The publishers' offered QoS (for channel metadata) and how many there are (sequence
        gaps are only counted as lost while exactly one publisher is matched)."""
        with self._cond:
            self._offered_qos[topic_index] = [dict(p) for p in offered_qos]
            self._publisher_counts[topic_index] = int(publisher_count)

    def offer(self, topic_index: int, data: bytes, receive_ns: int,
              sequence: int | None = None) -> bool:
        """Hand one serialized message to the episode; False when it had to be dropped."""
        topic = self.topics[topic_index]
        stamp = rb.cdr_header_stamp_ns(data) if topic.definition.has_leading_header else None
        item = _Queued(topic_index, int(receive_ns), int(receive_ns) if stamp is None else stamp,
                       data, 0 if sequence is None else int(sequence))
        with self._cond:
            if topic.latched:
                self._latched[topic_index] = item
            ep = self._episode
            if ep is None or ep.stopping:
                return True
            counters = ep.counters[topic_index]
            counters.received += 1
            if ep.last_log_ns is None or item.log_ns > ep.last_log_ns:
                ep.last_log_ns = item.log_ns
            if sequence is not None:
                last = ep.last_sequence.get(topic_index)
                if (last is not None and sequence > last + 1
                        and self._publisher_counts.get(topic_index) == 1):
                    counters.dds_gaps += sequence - last - 1
                ep.last_sequence[topic_index] = sequence
            if ep.queued_bytes + len(data) > self._max_queue_bytes:
                counters.dropped_queue_full += 1
                return False
            ep.queue.append(item)
            ep.queued_bytes += len(data)
            self._cond.notify_all()
        return True

    def start(self, info: EpisodeInfo, now_ns: int) -> _Episode:
        """Open a new episode file and start writing; raises EpisodeError if it cannot."""
        with self._cond:
            if self._episode is not None:
                raise EpisodeError(f"episode {self._episode.name} is still being recorded; "
                                   f"stop or discard it first")
            out = self.settings.output_path
            try:
                out.mkdir(parents=True, exist_ok=True)
                free_mb = shutil.disk_usage(out).free / MB
            except OSError as exc:
                raise EpisodeError(f"cannot use output directory {out}: {exc}") from exc
            if free_mb < self.settings.min_free_space_mb:
                raise EpisodeError(f"only {free_mb:.0f} MB free in {out} (need "
                                   f"{self.settings.min_free_space_mb:.0f} MB to start)")
            name = self._unused_name(out, episode_name(self.settings.episode_prefix or info.task))
            directory = out / name
            try:
                directory.mkdir()
                writer = EpisodeWriter(directory / bag_file_name(name),
                                       compression=self.settings.compression,
                                       chunk_size=int(self.settings.chunk_size_mb * MB),
                                       fsync=self.settings.fsync,
                                       chunk_crc=self.settings.chunk_crc,
                                       direct_io=self.settings.direct_io)
                writer.add_metadata(EPISODE_RECORD, episode_record(name, info, OUTCOME_RECORDING,
                                                                   start_ns=now_ns))
                writer.add_metadata(TOPICS_RECORD, {t.key: t.name for t in self.topics if t.key})
                writer.add_rosbag2_metadata()
                writer.flush()
                fsync_directory(out)
            except OSError as exc:
                shutil.rmtree(directory, ignore_errors=True)
                raise EpisodeError(f"cannot create episode {directory}: {exc}") from exc
            ep = _Episode(name=name, path=writer.path, info=info, start_ns=int(now_ns),
                          writer=writer, counters=[TopicCounters() for _ in self.topics])
            # Latched topics (the instruction) published before the episode belong to it too.
            for item in self._latched.values():
                ep.queue.append(_Queued(item.topic_index, int(now_ns), item.publish_ns,
                                        item.data, item.sequence))
                ep.queued_bytes += len(item.data)
                ep.counters[item.topic_index].received += 1
            ep.thread = threading.Thread(target=self._write_loop, args=(ep,),
                                         name=f"star-record-{name}", daemon=True)
            self._episode = ep
            ep.thread.start()
            return ep

    def stop(self, now_ns: int, *, info: EpisodeInfo | None = None) -> EpisodeResult:
        """Drain the queue, close the file (outcome success) and return how it went."""
        return self._finish(now_ns, discard=False, info=info)

    def discard(self, now_ns: int) -> EpisodeResult:
        """Stop the episode and delete its directory."""
        return self._finish(now_ns, discard=True, info=None)

    def end(self, now_ns: int, reason: str) -> str | None:
        """End the running episode now as failed, for ``reason`` (e.g. its clock jumped back),
        without waiting: the writer drains what was queued and seals the file; the result goes
        to ``on_episode_end``. Returns the episode's name, or None when none was recording."""
        try:
            return self._finish(now_ns, discard=False, info=None, outcome=OUTCOME_FAILED,
                                reason=reason, wait=False).name
        except EpisodeError:
            return None

    def shutdown(self, now_ns: int) -> EpisodeResult | None:
        """Close a running episode cleanly (node shutdown); None when idle."""
        try:
            return self.stop(now_ns)
        except EpisodeError:
            return None

    # -- internals --------------------------------------------------------------------------
    @staticmethod
    def _unused_name(out: Path, base: str) -> str:
        name, k = base, 1
        while (out / name).exists():
            k += 1
            name = f"{base}_{k}"
        return name

    def _finish(self, now_ns: int, *, discard: bool, info: EpisodeInfo | None,
                outcome: str = OUTCOME_SUCCESS, reason: str = "", wait: bool = True):
        with self._cond:
            ep = self._episode
            if ep is None or ep.stopping:
                last = f" (the last one ended: {self.last_result.summary()})" if (
                    ep is None and self.last_result is not None) else ""
                raise EpisodeError(f"no episode is being recorded{last}")
            ep.stopping, ep.discard, ep.stop_ns = True, discard, int(now_ns)
            ep.outcome, ep.reason = outcome, reason
            if info is not None:
                ep.info = info
            self._cond.notify_all()
        if not wait:
            return ep
        ep.thread.join()
        return ep.result

    def _write_loop(self, ep: _Episode) -> None:
        channel_ids: dict[int, int] = {}
        period = self.settings.flush_period_s
        next_flush = time.monotonic() + period
        last_counters: dict[str, str] | None = None
        failure: BaseException | None = None
        try:
            while True:
                with self._cond:
                    while not ep.queue and not ep.stopping and time.monotonic() < next_flush:
                        self._cond.wait(max(0.0, next_flush - time.monotonic()))
                    item = ep.queue[0] if ep.queue else None
                    qos = self._offered_qos.get(item.topic_index, []) if item else []
                if item is not None:
                    channel = channel_ids.get(item.topic_index)
                    if channel is None:
                        channel = ep.writer.add_channel(self.topics[item.topic_index], qos)
                        channel_ids[item.topic_index] = channel
                    ep.writer.write(channel, item.log_ns, item.publish_ns, item.data,
                                    item.sequence)
                    with self._cond:
                        ep.queue.popleft()
                        ep.queued_bytes -= len(item.data)
                        ep.counters[item.topic_index].written += 1
                if time.monotonic() >= next_flush:
                    with self._cond:
                        counters = self._counters_record(ep)
                    ep.writer.flush([] if counters == last_counters else
                                    [(STATS_RECORD, counters)])
                    last_counters = counters
                    next_flush = time.monotonic() + period
                if item is None and ep.stopping:
                    break
            if ep.discard:
                ep.writer.abandon()
                shutil.rmtree(ep.path.parent, ignore_errors=True)
                self._end(ep, "discarded", "", deleted=True)
            else:
                ep.writer.close(self._final_records(ep, ep.outcome, ep.reason))
                self._end(ep, ep.outcome, ep.reason)
        except Exception as exc:  # a write error ends the episode; the node keeps serving
            failure = exc
        if failure is not None:
            self._fail(ep, failure)

    def _counters_record(self, ep: _Episode) -> dict[str, str]:
        """The ``star_recorder`` record of the counters now (lock held)."""
        return stats_record({t.name: c for t, c in zip(self.topics, ep.counters)})

    def _final_records(self, ep: _Episode, outcome: str, reason: str) -> list[tuple[str, dict]]:
        counters = {t.name: c for t, c in zip(self.topics, ep.counters)}
        # The stop time on the episode's clock: the request's, else (a write error) the newest
        # receive time (the start's clock too: both come from the node).
        stop_ns = ep.stop_ns if ep.stop_ns is not None else (ep.last_log_ns or ep.start_ns)
        return [(EPISODE_RECORD, episode_record(ep.name, ep.info, outcome, reason=reason,
                                                start_ns=ep.start_ns, stop_ns=stop_ns)),
                (STATS_RECORD, stats_record(counters))]

    def _fail(self, ep: _Episode, failure: BaseException) -> None:
        reason = f"write error: {type(failure).__name__}: {failure}"
        with self._cond:
            ep.stopping = True
            for item in ep.queue:
                ep.counters[item.topic_index].dropped_write_error += 1
            ep.queue.clear()
            ep.queued_bytes = 0
        ep.writer.abandon()
        # Handed to the writer (counted written) but maybe in a chunk that never reached the
        # disk: what the sealed file does not hold is dropped by the write error.
        handed = [(c.written, c.dropped_write_error) for c in ep.counters]
        by_name = {t.name: k for k, t in enumerate(self.topics)}

        def records_for(kept: Mapping[str, int]) -> list[tuple[str, dict]]:
            for k, c in enumerate(ep.counters):    # from the same baseline on every call
                c.written, c.dropped_write_error = handed[k]
            for name, k in by_name.items():
                in_file = kept.get(name, 0)
                c = ep.counters[k]
                c.dropped_write_error += c.written - in_file
                c.written = in_file
            return self._final_records(ep, OUTCOME_FAILED, reason)

        readable = True
        try:
            report = seal(ep.path, records_for)
            if not report.already_finished:
                write_bag_metadata_file(ep.path.parent, report.bag_metadata)
        except Exception as exc:  # even sealing failed: say so, keep the file for star-recover
            readable = False
            reason += f"; sealing the file failed too: {exc}"
        self._end(ep, OUTCOME_FAILED, reason, readable=readable)

    def _end(self, ep: _Episode, outcome: str, reason: str, *, readable: bool = True,
             deleted: bool = False) -> None:
        result = EpisodeResult(
            name=ep.name, path=ep.path, outcome=outcome, reason=reason,
            counters={t.name: c for t, c in zip(self.topics, ep.counters)},
            duration_s=time.monotonic() - ep.started_monotonic, readable=readable,
            deleted=deleted)
        with self._cond:
            ep.result = result
            self.last_result = result
            self._episode = None
        if outcome == OUTCOME_FAILED and self._on_episode_end is not None:
            self._on_episode_end(result)
