"""One episode's MCAP file, written the way rosbag2's MCAP storage writes a bag file.

The bag directory is ``<output_dir>/<name>/`` holding ``<name>_0.mcap`` (the name rosbag2's
sequential writer gives the first file, which ``ros2 bag reindex`` expects) and, once the file
is closed, rosbag2's ``metadata.yaml``. The file is written past the page cache (``O_DIRECT``,
:mod:`.direct_file`) where the file system allows it. Write errors propagate as ``OSError``;
the caller then abandons the writer and seals the file (``recover.seal``).
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from . import rosbag2_format as rb
from .direct_file import DirectFile, open_episode_file
from .message_definitions import SCHEMA_ENCODING, MessageDefinition

LIBRARY = f"star_teleop-recorder/0.1.0 ({LIBRARY_IDENTIFIER})"
COMPRESSION_TYPES = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
                     "zstd": CompressionType.ZSTD}


@dataclass(frozen=True)
class RecordedTopic:
    """A topic the recorder writes: resolved name, type definition, whether it is latched, and
    the contract key it carries ("" for none)."""

    name: str
    definition: MessageDefinition
    latched: bool = False
    key: str = ""


def bag_file_name(episode_name: str) -> str:
    """``<name>_0.mcap``: the first (and only) storage file of the bag directory ``<name>/``."""
    return f"{episode_name}_0.mcap"


def fsync_directory(directory: Path) -> None:
    """Make a created/renamed directory entry durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bag_metadata_file(directory: Path, metadata: dict) -> Path:
    """Write rosbag2's ``metadata.yaml`` into a bag directory (atomically, via a rename)."""
    target = directory / "metadata.yaml"
    temporary = directory / ".metadata.yaml.tmp"
    temporary.write_text(rb.metadata_yaml_file(metadata), encoding="utf-8")
    os.replace(temporary, target)
    return target


class EpisodeWriter:
    """Schemas, channels (with rosbag2 metadata), messages and metadata records of one bag file."""

    def __init__(self, path: Path, *, compression: str = "none", chunk_size: int = 4 << 20,
                 fsync: bool = False, chunk_crc: bool = False, direct_io: bool = True) -> None:
        self.path = Path(path)
        self.compression = compression
        self._fsync = fsync
        # Never an existing episode; past the page cache where the file system allows it.
        self._file = open_episode_file(self.path, direct_io)
        self.direct_io = isinstance(self._file, DirectFile)
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=COMPRESSION_TYPES[compression], enable_crcs=chunk_crc)
        self._mcap.start(profile=rb.PROFILE, library=LIBRARY)
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._topics: dict[int, rb.TopicSummary] = {}
        self.first_log_ns: int | None = None
        self.last_log_ns: int | None = None

    def add_channel(self, topic: RecordedTopic, offered_qos: Sequence[Mapping]) -> int:
        """Register ``topic`` (once) and return its channel id."""
        if topic.name in self._channel_ids:
            return self._channel_ids[topic.name]
        definition = topic.definition
        schema_id = self._schema_ids.get(definition.type_name)
        if schema_id is None:
            schema_id = self._mcap.register_schema(definition.type_name, SCHEMA_ENCODING,
                                                   definition.schema_data)
            self._schema_ids[definition.type_name] = schema_id
        channel_id = self._mcap.register_channel(
            topic.name, rb.MESSAGE_ENCODING, schema_id,
            rb.channel_metadata(offered_qos, definition.type_hash))
        self._channel_ids[topic.name] = channel_id
        self._topics[channel_id] = rb.TopicSummary(topic.name, definition.type_name,
                                                   definition.type_hash,
                                                   [dict(p) for p in offered_qos])
        return channel_id

    def write(self, channel_id: int, log_ns: int, publish_ns: int, data: bytes,
              sequence: int = 0) -> None:
        """Append one serialized message (log time = receive time, publish time = source stamp)."""
        self._mcap.add_message(channel_id, log_time=log_ns, data=data, publish_time=publish_ns,
                               sequence=sequence & 0xFFFFFFFF)
        self._topics[channel_id].message_count += 1
        if self.first_log_ns is None or log_ns < self.first_log_ns:
            self.first_log_ns = log_ns
        if self.last_log_ns is None or log_ns > self.last_log_ns:
            self.last_log_ns = log_ns

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def bag_metadata(self) -> dict:
        """rosbag2's BagMetadata of what was written so far."""
        return rb.bag_metadata(file_name=self.path.name, topics=list(self._topics.values()),
                               start_ns=self.first_log_ns, end_ns=self.last_log_ns)

    def add_rosbag2_metadata(self) -> None:
        self.add_metadata(rb.ROSBAG2_METADATA_NAME, rb.rosbag2_metadata_record(self.bag_metadata()))

    def flush(self, records: Sequence[tuple[str, Mapping[str, str]]] = ()) -> None:
        """Close the chunk in progress, append the metadata ``records`` after it (so they describe
        every message before them) and hand everything to the OS (fsync if configured)."""
        self._mcap.flush()
        for name, data in records:
            self.add_metadata(name, data)
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self, metadata_records: Sequence[tuple[str, Mapping[str, str]]] = ()) -> dict:
        """Write the final metadata records, the summary and the footer; fsync; return the
        bag metadata (also written to the bag directory's metadata.yaml)."""
        for name, data in metadata_records:
            self.add_metadata(name, data)
        self.add_rosbag2_metadata()
        self._mcap.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        metadata = self.bag_metadata()
        write_bag_metadata_file(self.path.parent, metadata)
        fsync_directory(self.path.parent)
        return metadata

    def abandon(self) -> None:
        """Drop the writer after a write error; the file stays as the OS has it."""
        if isinstance(self._file, DirectFile):
            self._file.abandon()    # the unwritten tail is gone; seal() cuts the file there
            return
        try:
            self._file.close()
        except OSError:
            pass  # the buffered tail that failed to write is gone; seal() cuts the file there
