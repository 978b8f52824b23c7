"""Seal an unfinished MCAP episode file in place: after a crash, a ``kill -9`` or a write error.

An unfinished file is a valid MCAP prefix up to its last complete record, followed by a torn
tail. ``seal`` scans it record by record (verifying each chunk's CRC), cuts it after the last
good record, and appends what a clean close would have written: the final metadata records,
DataEnd, the summary (schemas, channels, statistics, chunk/metadata/attachment indexes,
summary offsets) and the footer. Nothing is copied, so it also works on a nearly full disk;
if even the few KB of summary do not fit, it gives up the last chunk to make room.

``star-recover`` / ``ros2 run star_teleop recover`` applies this to episode directories.
(The Go ``mcap recover`` CLI is an alternative that writes a repaired copy instead.)
"""
from __future__ import annotations

import argparse
import errno
import os
import struct
import sys
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Message, MessageIndex, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)
from mcap.stream_reader import get_chunk_data_stream

from star_msgs_py.cli import cli_main

from . import rosbag2_format as rb
from .episode_metadata import (EPISODE_RECORD, OUTCOME_RECOVERED, STATS_RECORD, last_record,
                               parse_stats_record, recovered_counters, stats_record)
from .episode_writer import fsync_directory, write_bag_metadata_file

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_RECORD_HEAD = struct.Struct("<BQ")
_ROOM_ERRORS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT}


class UnrecoverableError(RuntimeError):
    """The file holds no complete MCAP header, so there is nothing to keep."""


@dataclass
class _Unit:
    """One complete top-level record of the data section and what the summary needs of it."""

    end: int
    chunk_index: ChunkIndex | None = None
    expected_index_channels: frozenset[int] = frozenset()
    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    message_times: dict[int, list[int]] = field(default_factory=dict)  # channel -> [count, min, max]
    message_index: dict[int, list[tuple[int, int]]] = field(default_factory=dict)  # chunk's own
    metadata: tuple[str, dict[str, str], MetadataIndex] | None = None
    attachment_index: AttachmentIndex | None = None


@dataclass
class Scan:
    """Where an MCAP file's good records end, and what they hold."""

    size: int
    finished: bool
    header_end: int
    units: list[_Unit]
    stop_reason: str

    @property
    def good_end(self) -> int:
        return self.units[-1].end if self.units else self.header_end


@dataclass
class SealReport:
    """What ``seal`` did to one file."""

    path: Path
    already_finished: bool
    message_count: int = 0
    last_log_ns: int | None = None
    bytes_cut: int = 0
    chunks_dropped_for_room: int = 0
    stop_reason: str = ""
    topics: dict[str, int] = field(default_factory=dict)
    bag_metadata: dict = field(default_factory=dict)

    def summary(self) -> str:
        if self.already_finished:
            return f"{self.path}: already a finished MCAP file, left as it is"
        return (f"{self.path}: sealed with {self.message_count} messages on {len(self.topics)} "
                f"topics; cut {self.bytes_cut} bytes of torn tail ({self.stop_reason})"
                + (f"; dropped the last {self.chunks_dropped_for_room} chunk(s) to make room "
                   f"for the index" if self.chunks_dropped_for_room else ""))


def is_finished(path: Path) -> bool:
    """True when the file ends in a footer and the closing magic (a cleanly closed MCAP)."""
    with open(path, "rb") as handle:
        handle.seek(0, os.SEEK_END)
        size = handle.tell()
        if size < 2 * len(MAGIC) + 9 + 20:
            return False
        handle.seek(size - len(MAGIC) - 29)
        tail = handle.read()
    return tail[-len(MAGIC):] == MAGIC and tail[0] == Opcode.FOOTER


def scan(path: Path) -> Scan:
    """Read the file record by record until its end or the first torn or corrupt record."""
    with open(path, "rb") as handle:
        handle.seek(0, os.SEEK_END)
        size = handle.tell()
        handle.seek(0)
        if handle.read(len(MAGIC)) != MAGIC:
            raise UnrecoverableError(f"{path} does not start with the MCAP magic")
        head = handle.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size or head[0] != Opcode.HEADER:
            raise UnrecoverableError(f"{path} has no complete MCAP header record")
        header_len = _RECORD_HEAD.unpack(head)[1]
        if len(handle.read(header_len)) < header_len:
            raise UnrecoverableError(f"{path} has no complete MCAP header record")
        offset = handle.tell()
        header_end = offset
        units: list[_Unit] = []
        while True:
            head = handle.read(_RECORD_HEAD.size)
            if not head:
                return Scan(size, False, header_end, units, "file ends without a footer")
            if len(head) < _RECORD_HEAD.size:
                return Scan(size, False, header_end, units, f"torn record head at byte {offset}")
            opcode, length = _RECORD_HEAD.unpack(head)
            if length > size - offset:
                return Scan(size, False, header_end, units,
                            f"torn record (opcode {opcode:#x}) at byte {offset}")
            body = handle.read(length)
            end = offset + _RECORD_HEAD.size + length
            if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                finished = opcode == Opcode.FOOTER or is_finished(path)
                return Scan(size, finished, header_end, units,
                            "finished" if finished else "summary section is incomplete")
            try:
                unit = _parse_unit(opcode, body, offset, end, units)
            except Exception as exc:  # a corrupt record: keep everything before it
                return Scan(size, False, header_end, units,
                            f"corrupt record (opcode {opcode:#x}) at byte {offset}: {exc}")
            if unit is not None:
                units.append(unit)
            offset = end


def _parse_unit(opcode: int, body: bytes, offset: int, end: int,
                units: list[_Unit]) -> _Unit | None:
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.CHUNK:
        chunk = Chunk.read(stream)
        unit = _Unit(end=end)
        records, size = get_chunk_data_stream(chunk, validate_crc=True)
        while records.count < size:
            position = records.count
            inner_opcode, inner_length = records.read1(), records.read8()
            if inner_opcode == Opcode.SCHEMA:
                unit.schemas.append(Schema.read(records))
            elif inner_opcode == Opcode.CHANNEL:
                unit.channels.append(Channel.read(records))
            elif inner_opcode == Opcode.MESSAGE:
                message = Message.read(records, inner_length)
                _count(unit, message.channel_id, message.log_time)
                unit.message_index.setdefault(message.channel_id, []).append(
                    (message.log_time, position))
            else:
                records.read(inner_length)
        unit.expected_index_channels = frozenset(unit.message_times)
        unit.chunk_index = ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=offset, chunk_length=end - offset, message_index_offsets={},
            message_index_length=0, compression=chunk.compression,
            compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size)
        return unit
    if opcode == Opcode.MESSAGE_INDEX:
        index = MessageIndex.read(stream)
        owner = next((u for u in reversed(units) if u.chunk_index is not None), None)
        if owner is not None:
            owner.chunk_index.message_index_offsets[index.channel_id] = offset
            owner.chunk_index.message_index_length = end - (owner.end)
        return _Unit(end=end)
    if opcode == Opcode.SCHEMA:
        return _Unit(end=end, schemas=[Schema.read(stream)])
    if opcode == Opcode.CHANNEL:
        return _Unit(end=end, channels=[Channel.read(stream)])
    if opcode == Opcode.MESSAGE:
        message = Message.read(stream, len(body))
        unit = _Unit(end=end)
        _count(unit, message.channel_id, message.log_time)
        return unit
    if opcode == Opcode.METADATA:
        record = Metadata.read(stream)
        return _Unit(end=end, metadata=(record.name, dict(record.metadata),
                                        MetadataIndex(offset=offset, length=end - offset,
                                                      name=record.name)))
    if opcode == Opcode.ATTACHMENT:
        record = Attachment.read(stream)
        return _Unit(end=end, attachment_index=AttachmentIndex(
            offset=offset, length=end - offset, create_time=record.create_time,
            log_time=record.log_time, data_size=len(record.data), name=record.name,
            media_type=record.media_type))
    return _Unit(end=end)  # records the summary does not index (e.g. unknown opcodes)


def _indexes_complete(unit: _Unit) -> bool:
    return set(unit.chunk_index.message_index_offsets) == unit.expected_index_channels


def _rebuild_message_indexes(unit: _Unit, start: int) -> bytes:
    """MessageIndex records for a chunk whose own were torn, to be written at ``start`` (right
    after the chunk); updates the unit's chunk index to point at them."""
    builder = RecordBuilder()
    offsets = {}
    for channel_id, entries in unit.message_index.items():
        offsets[channel_id] = start + builder.count
        MessageIndex(channel_id=channel_id, records=entries).write(builder)
    data = builder.end()
    unit.chunk_index.message_index_offsets = offsets
    unit.chunk_index.message_index_length = len(data)
    return data


def _count(unit: _Unit, channel_id: int, log_time: int) -> None:
    entry = unit.message_times.get(channel_id)
    if entry is None:
        unit.message_times[channel_id] = [1, log_time, log_time]
    else:
        entry[0] += 1
        entry[1] = min(entry[1], log_time)
        entry[2] = max(entry[2], log_time)


@dataclass
class _Contents:
    """The summary's view of a prefix of units."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    counts: dict[int, int]
    start: int | None
    end: int | None
    chunk_indexes: list[ChunkIndex]
    metadata: list[tuple[str, dict[str, str], MetadataIndex]]
    attachment_indexes: list[AttachmentIndex]


def _contents(units: Sequence[_Unit]) -> _Contents:
    contents = _Contents({}, {}, {}, None, None, [], [], [])
    for unit in units:
        for schema in unit.schemas:
            contents.schemas.setdefault(schema.id, schema)
        for channel in unit.channels:
            contents.channels.setdefault(channel.id, channel)
        for channel_id, (count, first, last) in unit.message_times.items():
            contents.counts[channel_id] = contents.counts.get(channel_id, 0) + count
            contents.start = first if contents.start is None else min(contents.start, first)
            contents.end = last if contents.end is None else max(contents.end, last)
        if unit.chunk_index is not None:
            index = unit.chunk_index
            if not _indexes_complete(unit):
                # A chunk in the middle whose indexes are torn (not written by this recorder):
                # MCAP readers that use the summary then scan the chunk itself.
                index = ChunkIndex(**{**index.__dict__, "message_index_offsets": {},
                                      "message_index_length": 0})
            contents.chunk_indexes.append(index)
        if unit.metadata is not None:
            contents.metadata.append(unit.metadata)
        if unit.attachment_index is not None:
            contents.attachment_indexes.append(unit.attachment_index)
    return contents


def rosbag2_metadata(contents: _Contents, file_name: str) -> dict:
    """rosbag2's BagMetadata for the sealed file, from its channels and their counts."""
    topics = []
    for channel_id, channel in contents.channels.items():
        schema = contents.schemas.get(channel.schema_id)
        qos_text = channel.metadata.get("offered_qos_profiles", "")
        topics.append(rb.TopicSummary(
            name=channel.topic, type_name=schema.name if schema else "",
            type_hash=channel.metadata.get("topic_type_hash", ""),
            offered_qos_profiles=list(yaml.safe_load(qos_text) or []) if qos_text else [],
            message_count=contents.counts.get(channel_id, 0)))
    return rb.bag_metadata(file_name=file_name, topics=topics, start_ns=contents.start,
                           end_ns=contents.end)


def _summary_bytes(contents: _Contents, metadata_indexes: list[MetadataIndex],
                   summary_start: int) -> tuple[bytes, int]:
    builder = RecordBuilder()
    offsets: list[SummaryOffset] = []

    def group(opcode: Opcode, records) -> None:
        start = builder.count
        for record in records:
            record.write(builder)
        if builder.count > start:
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))

    counts = {cid: n for cid, n in contents.counts.items()}
    group(Opcode.SCHEMA, contents.schemas.values())
    group(Opcode.CHANNEL, contents.channels.values())
    group(Opcode.STATISTICS, [Statistics(
        message_count=sum(counts.values()), schema_count=len(contents.schemas),
        channel_count=len(contents.channels), attachment_count=len(contents.attachment_indexes),
        metadata_count=len(metadata_indexes), chunk_count=len(contents.chunk_indexes),
        message_start_time=contents.start or 0, message_end_time=contents.end or 0,
        channel_message_counts=counts)])
    group(Opcode.CHUNK_INDEX, contents.chunk_indexes)
    group(Opcode.ATTACHMENT_INDEX, contents.attachment_indexes)
    group(Opcode.METADATA_INDEX, metadata_indexes)
    offset_start = summary_start + builder.count
    for summary_offset in offsets:
        summary_offset.write(builder)
    return builder.end(), offset_start


def _write_tail(path: Path, cut: int, contents: _Contents,
                records: Sequence[tuple[str, Mapping[str, str]]], prefix: bytes = b"") -> None:
    data = RecordBuilder()
    data.write(prefix)
    metadata_indexes = [index for _, _, index in contents.metadata]
    for name, values in records:
        start = data.count
        Metadata(name=name, metadata={str(k): str(v) for k, v in values.items()}).write(data)
        metadata_indexes.append(MetadataIndex(offset=cut + start, length=data.count - start,
                                              name=name))
    DataEnd(data_section_crc=0).write(data)
    data_bytes = data.end()
    summary_start = cut + len(data_bytes)
    summary, summary_offset_start = _summary_bytes(contents, metadata_indexes, summary_start)
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                     crc)
    footer = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
           summary_crc=crc).write(footer)
    with open(path, "r+b") as handle:
        handle.truncate(cut)
        handle.seek(cut)
        handle.write(data_bytes + summary + footer.end() + MAGIC)
        handle.flush()
        os.fsync(handle.fileno())


RecordsFor = Callable[[dict[str, int]], Sequence[tuple[str, Mapping[str, str]]]]
"""Builds the metadata records to append, given the messages kept per topic."""


def seal(path: str | Path, records_for: RecordsFor = lambda kept: (), *,
         found: Scan | None = None) -> SealReport:
    """Finish an unfinished MCAP file in place, appending ``records_for(kept)`` and a fresh
    ``rosbag2`` record. A finished file is left untouched."""
    path = Path(path)
    found = scan(path) if found is None else found
    if found.finished:
        return SealReport(path, already_finished=True)
    units = list(found.units)
    dropped = 0
    while True:
        prefix = b""
        last_chunk = max((k for k, u in enumerate(units) if u.chunk_index is not None),
                         default=None)
        if last_chunk is not None and not _indexes_complete(units[last_chunk]):
            # Torn right after the last chunk: write its message indexes afresh.
            units = units[:last_chunk + 1]
            prefix = _rebuild_message_indexes(units[-1], units[-1].end)
        cut = units[-1].end if units else found.header_end
        contents = _contents(units)
        kept = {contents.channels[cid].topic: n for cid, n in contents.counts.items()
                if cid in contents.channels}
        metadata = rosbag2_metadata(contents, path.name)
        records = [*records_for(kept),
                   (rb.ROSBAG2_METADATA_NAME, rb.rosbag2_metadata_record(metadata))]
        try:
            _write_tail(path, cut, contents, records, prefix)
            break
        except OSError as exc:
            if exc.errno not in _ROOM_ERRORS or last_chunk is None:
                raise
            units = units[:last_chunk]
            dropped += 1
    return SealReport(path, already_finished=False, message_count=sum(contents.counts.values()),
                      last_log_ns=contents.end, bytes_cut=found.size - cut,
                      chunks_dropped_for_room=dropped, stop_reason=found.stop_reason,
                      topics=kept, bag_metadata=metadata)


def metadata_records(found: Scan) -> list[tuple[str, dict[str, str]]]:
    """All ``(name, data)`` metadata records in the good part of a scanned file."""
    return [unit.metadata[:2] for unit in found.units if unit.metadata is not None]


def recover_file(path: Path, reason: str = "the recorder stopped without closing the file "
                                          "(crash or kill)") -> SealReport:
    """Seal one episode file after a crash: outcome ``recovered``; rewrite ``metadata.yaml``."""
    path = Path(path)
    found = scan(path)
    if found.finished:
        return SealReport(path, already_finished=True)
    records = metadata_records(found)
    episode = last_record(records, EPISODE_RECORD) or {}
    episode.update(outcome=OUTCOME_RECOVERED, reason=reason)
    stats = last_record(records, STATS_RECORD)     # the recorder's counters at its last flush
    last = parse_stats_record(stats) if stats else {}

    def records_for(kept: dict[str, int]):
        # What came after the last counters record died with the recorder: not complete.
        return [(EPISODE_RECORD, episode), (STATS_RECORD, stats_record(
            {t: recovered_counters(last.get(t), kept.get(t, 0)) for t in {*kept, *last}}))]

    report = seal(path, records_for, found=found)
    write_bag_metadata_file(path.parent, report.bag_metadata)
    fsync_directory(path.parent)
    return report


def episode_files(target: Path) -> list[Path]:
    """The MCAP files of an episode directory (or the file itself)."""
    if target.is_dir():
        return sorted(target.glob("*.mcap"))
    return [target]


@cli_main("star-recover")
def main(argv: Sequence[str] | None = None) -> int:
    """``star-recover``: seal unfinished episode files so every MCAP reader opens them."""
    parser = argparse.ArgumentParser(
        prog="star_teleop recover",
        description="Seal MCAP episode files left unfinished by a crash or kill -9 (in place: "
                    "cut the torn tail, append the index and footer, rewrite metadata.yaml).")
    parser.add_argument("paths", nargs="+", type=Path,
                        help="episode directories or .mcap files (finished ones are left alone)")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    status = 0
    for target in args.paths:
        files = episode_files(target)
        if not files:
            print(f"{target}: no .mcap file found", file=sys.stderr)
            status = 1
        for path in files:
            try:
                print(recover_file(path).summary())
            except (OSError, UnrecoverableError) as exc:
                print(f"{path}: cannot recover: {exc}", file=sys.stderr)
                status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
