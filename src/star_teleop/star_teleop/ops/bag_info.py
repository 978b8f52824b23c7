"""``star-ops bag``: a summary of an episode's MCAP like ``ros2 bag info``, plus what the
recorder wrote about it (task, outcome, per-topic drops), read with the mcap library alone."""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from mcap.reader import make_reader

from ..recording.episode_metadata import EPISODE_RECORD, STATS_RECORD, last_record
from ..recording.recover import episode_files


def _when(ns: int) -> str:
    if ns > 10**17:      # wall time: a date
        text = datetime.fromtimestamp(ns / 1e9, tz=timezone.utc).isoformat(timespec="milliseconds")
        return f"{text} ({ns / 1e9:.3f})"
    return f"{ns / 1e9:.3f} s (sim time)"


def bag_summary(target: str | Path) -> str:
    """The summary of every MCAP file of an episode directory, a directory of episodes, or
    one file."""
    target = Path(target)
    files = episode_files(target)
    if not files and target.is_dir():
        files = [f for child in sorted(target.iterdir()) if child.is_dir()
                 for f in episode_files(child)]
    if not files:
        raise FileNotFoundError(f"no .mcap file at {target}")
    return "\n\n".join(_file_summary(path) for path in files)


def _file_summary(path: Path) -> str:
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError(f"{path}: no summary section (unfinished? star-recover seals it)")
        stats = summary.statistics
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    start, end = stats.message_start_time, stats.message_end_time
    lines = [f"Files:             {path}",
             f"Bag size:          {path.stat().st_size / 2**20:.1f} MiB",
             "Storage id:        mcap",
             f"Duration:          {(end - start) / 1e9:.3f}s",
             f"Start:             {_when(start)}",
             f"End:               {_when(end)}",
             f"Messages:          {stats.message_count}"]
    channels = sorted(summary.channels.values(), key=lambda c: c.topic)
    topics = []
    for channel in channels:
        schema = summary.schemas.get(channel.schema_id)
        count = stats.channel_message_counts.get(channel.id, 0)
        topics.append(f"Topic: {channel.topic} | Type: {schema.name if schema else '?'} | "
                      f"Count: {count} | Serialization Format: {channel.message_encoding}")
    lines.append("Topic information: " + ("\n                   ".join(topics) or "-"))
    episode = last_record(metadata, EPISODE_RECORD)
    if episode:
        lines.append(f"Episode:           task {episode.get('task', '')!r}, outcome "
                     f"{episode.get('outcome', '')!r}"
                     + (f" ({episode['reason']})" if episode.get("reason") else "")
                     + (f", operator {episode['operator']!r}" if episode.get("operator") else ""))
    counters = last_record(metadata, STATS_RECORD)
    if counters and counters.get("total_dropped") not in (None, "0"):
        lines.append(f"Dropped:           {counters['total_dropped']} messages (star_recorder)")
    return "\n".join(lines)
