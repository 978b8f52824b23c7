"""Write MCAP episodes of synthetic contract traffic with exactly known stamps (no DDS), for the
exporter and recovery tests: the recorder's own EpisodeWriter, publish time = header stamp."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from rclpy.serialization import serialize_message

from star_msgs_py.contract import TOPICS
from star_teleop.dataset.streams import STREAMS
from star_teleop.recording.episode_metadata import (EPISODE_RECORD, OUTCOME_SUCCESS,
                                                    TOPICS_RECORD, EpisodeInfo, episode_record)
from star_teleop.recording.episode_writer import EpisodeWriter, RecordedTopic, bag_file_name
from star_teleop.recording.message_definitions import message_definition
from star_teleop.recording.synthetic_traffic import NS, SyntheticRobot, stream_rate_hz

START_NS = 1_700_000_000 * NS


def stream_stamps(key: str, duration_s: float, *, start_ns: int = START_NS,
                  phase_ns: int = 0) -> list[int]:
    """Stamps of a stream at its contract rate over ``duration_s``."""
    period = NS / stream_rate_hz(key)
    count = int(duration_s * stream_rate_hz(key)) + 1
    return [start_ns + phase_ns + round(k * period) for k in range(count)]


def write_episode(directory: Path, robot: SyntheticRobot, stamps: Mapping[str, Sequence[int]],
                  *, latency_ns: int = 2_000_000, name: str = "synthetic",
                  replace: Mapping[tuple[str, int], object] | None = None,
                  renamed: Mapping[str, str] | None = None,
                  topics_record: Mapping[str, str] | None = None) -> Path:
    """An episode directory with ``<name>_0.mcap`` holding ``robot``'s messages at ``stamps``
    (``replace[(key, stamp)]``, when given, is written instead of the robot's message; stream
    ``key`` goes to topic ``renamed[key]`` instead of its contract name; ``topics_record`` is
    written as the recorder's ``star_topics`` record)."""
    replace, renamed = replace or {}, renamed or {}
    directory = Path(directory) / name
    directory.mkdir(parents=True)
    writer = EpisodeWriter(directory / bag_file_name(name), compression="lz4", chunk_crc=True)
    if topics_record is not None:
        writer.add_metadata(TOPICS_RECORD, dict(topics_record))
    channels = {key: writer.add_channel(RecordedTopic(renamed.get(key, TOPICS[key].name),
                                                      message_definition(TOPICS[key].msg_type)), [])
                for key in stamps}
    events = sorted((t, key) for key, ts in stamps.items() for t in ts)
    for t, key in events:
        msg = replace.get((key, t)) or robot.message(key, t)
        writer.write(channels[key], t + latency_ns, t, serialize_message(msg))
    writer.close([(EPISODE_RECORD, episode_record(
        name, EpisodeInfo("flip", robot.message("instruction", 0).data, "tester"),
        OUTCOME_SUCCESS, start_ns=events[0][0], stop_ns=events[-1][0]))])
    return writer.path


def full_episode_stamps(duration_s: float, phases_ns: Mapping[str, int] | None = None
                        ) -> dict[str, list[int]]:
    """Every exported stream at its contract rate; the instruction once, before the start."""
    phases = phases_ns or {}
    stamps = {key: stream_stamps(key, duration_s, phase_ns=phases.get(key, 0))
              for key in STREAMS if key != "instruction"}
    stamps["instruction"] = [START_NS - NS]
    return stamps
