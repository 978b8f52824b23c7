"""Export recorded MCAP episodes to the 30 Hz HDF5 training dataset (``star-export``).

Per episode, two passes over the file: the first collects every stream's source stamps
(the MCAP publish time, which the recorder sets from the header stamp) and aligns them as of
each 30 Hz tick (``alignment``); the second decodes only the messages some frame uses and
writes them. Episode files appear atomically (written as ``.partial``, then renamed); the
dataset index and normalization statistics are rebuilt from all episode files at the end.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from tqdm import tqdm

from star_msgs_py.cli import cli_main
from star_msgs_py.contract import CONTROL_RATE_HZ, SIDES, TAXELS_PER_HAND, message_class, topic
from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status
from star_msgs_py.errors import ContractError
from star_msgs_py.taxels import default_layout
from star_msgs_py.vectors import HAND_DOF, RobotVector, dim_names, pack

from ..recording.clock_check import stamp_clock
from ..recording.episode_metadata import EPISODE_RECORD, TOPICS_RECORD, last_record
from ..recording.recover import episode_files, is_finished
from . import layout
from . import streams as st
from .alignment import GapError, Stream, align
from .decoding import FrameDecoder
from .norm_stats import compute_norm_stats, write_norm_stats
from .reader import episode_paths, read_state_action
from .settings import ExportSettings
from .sim_origin import SimOrigin

_TACTILE_IMAGE_BATCH = 64
_CLOCK_SPLIT_NS = 300 * 10**9    # first stamps this far apart: two clocks


class ExportError(ValueError):
    """An episode cannot become training frames (gap, bad message, unfinished file...)."""


@dataclass(frozen=True)
class EpisodeExport:
    name: str
    path: Path
    frames: int
    duration_s: float
    outcome: str          # how the recorder sealed the file (star_episode), not the task's outcome

    def summary(self) -> str:
        return (f"{self.name}: {self.frames} frames ({self.duration_s:.1f} s at "
                f"{CONTROL_RATE_HZ:g} Hz; recorder outcome {self.outcome or 'unknown'}, not the "
                f"task's) -> {self.path}")


def _frames_by_sample(chosen: np.ndarray) -> dict[int, np.ndarray]:
    """Sample index -> the frames that use it."""
    order = np.argsort(chosen, kind="stable")
    samples, starts = np.unique(chosen[order], return_index=True)
    return {int(s): frames for s, frames in zip(samples, np.split(order, starts[1:]))}


class _EpisodeSink:
    """Holds the small per-frame arrays in memory and streams images into the HDF5 file."""

    def __init__(self, h5: h5py.File, frames: int, settings: ExportSettings) -> None:
        self.h5 = h5
        self.frames = frames
        level = settings.image_compression_level
        self._image_compression = dict(compression="gzip", compression_opts=level) if level else {}
        self.images: dict[str, h5py.Dataset | None] = dict.fromkeys(st.CAMERA_STREAMS)
        self.forces = {side: np.full((frames, TAXELS_PER_HAND), np.nan, np.float32)
                       for side in SIDES}
        self.poses = {key: np.full((frames, 7), np.nan) for key in
                      (*st.STATE_POSE_STREAMS, *st.ACTION_POSE_STREAMS)}
        # Hand joints: measured (from /joint_states, per side) and commanded (per stream).
        self.measured_hands = {side: np.full((frames, HAND_DOF), np.nan) for side in SIDES}
        self.commanded_hands = {key: np.full((frames, HAND_DOF), np.nan)
                                for key in st.ACTION_HAND_STREAMS}
        self.instruction: list[str | None] = [None] * frames

    def put(self, key: str, frames: np.ndarray, value) -> None:
        if key in st.CAMERA_STREAMS:
            dataset = self.images[key]
            if dataset is None:
                dataset = self.h5.create_dataset(
                    layout.image_key(st.CAMERA_STREAMS[key]), (self.frames, *value.shape),
                    dtype=np.uint8, chunks=(1, *value.shape), **self._image_compression)
                self.images[key] = dataset
            elif dataset.shape[1:] != value.shape:
                raise ValueError(f"{key}: image size changed within the episode from "
                                 f"{dataset.shape[1:]} to {value.shape}")
            for frame in frames:
                dataset[int(frame)] = value
        elif key in st.TACTILE_STREAMS:
            self.forces[st.TACTILE_STREAMS[key]][frames] = value
        elif key == st.JOINT_STATE_STREAM:
            for side, joints in value.items():
                self.measured_hands[side][frames] = joints
        elif key in self.poses:
            self.poses[key][frames] = value
        elif key in st.ACTION_HAND_STREAMS:
            self.commanded_hands[key][frames] = value
        elif key == st.INSTRUCTION_STREAM:
            for frame in frames:
                self.instruction[int(frame)] = value

    def finish(self, ticks: np.ndarray, stamps: dict[str, np.ndarray]) -> None:
        h5 = self.h5
        h5.create_dataset(layout.TIMESTAMPS, data=ticks)
        state_poses = {s: k for k, s in st.STATE_POSE_STREAMS.items()}
        action_poses = {s: k for k, s in st.ACTION_POSE_STREAMS.items()}
        action_hands = {s: k for k, s in st.ACTION_HAND_STREAMS.items()}
        state = [pack(RobotVector(*(self.poses[state_poses[s]][k] for s in SIDES),
                                  *(self.measured_hands[s][k] for s in SIDES)))
                 for k in range(self.frames)]
        action = [pack(RobotVector(*(self.poses[action_poses[s]][k] for s in SIDES),
                                   *(self.commanded_hands[action_hands[s]][k] for s in SIDES)))
                  for k in range(self.frames)]
        h5.create_dataset(layout.STATE, data=np.stack(state))
        h5.create_dataset(layout.ACTION, data=np.stack(action))
        taxels = default_layout()
        for side, forces in self.forces.items():
            h5.create_dataset(layout.tactile_force_key(side), data=forces)
            images = h5.create_dataset(
                layout.tactile_image_key(side), (self.frames, taxels.image_size,
                                                 taxels.image_size, 3), dtype=np.float32,
                chunks=(1, taxels.image_size, taxels.image_size, 3), shuffle=True,
                compression="gzip", compression_opts=4)
            for start in range(0, self.frames, _TACTILE_IMAGE_BATCH):
                stop = min(start + _TACTILE_IMAGE_BATCH, self.frames)
                images[start:stop] = taxels.tactile_image(forces[start:stop])
        h5.create_dataset(layout.INSTRUCTION, data=self.instruction,
                          dtype=h5py.string_dtype("utf-8"))
        for key, values in stamps.items():
            h5.create_dataset(layout.source_stamp_key(key), data=values)


def clock_hint(stamps: Mapping[str, np.ndarray]) -> str:
    """Why a gap may be no gap: the streams' first stamps lie on different clocks (sim time
    next to wall time, a recording made with a node left off sim time); '' if they do not."""
    firsts = {key: int(values[0]) for key, values in stamps.items()
              if len(values) and key not in st.LATCHED_STREAMS}
    if not firsts or max(firsts.values()) - min(firsts.values()) <= _CLOCK_SPLIT_NS:
        return ""
    groups = defaultdict(list)
    for key, first in sorted(firsts.items()):
        groups[stamp_clock(first)].append(key)
    parts = "; ".join(f"{clock}: {', '.join(keys[:4])}{' ...' if len(keys) > 4 else ''}"
                      for clock, keys in sorted(groups.items()))
    return (f"; the streams are stamped on different clocks ({parts}): record with "
            f"use_sim_time:=true on every node next to star-sim (STAR_USE_SIM_TIME=1); the "
            f"recorder now refuses such a start")


def _read_stamps(reader, names: dict[str, str]) -> dict[str, np.ndarray]:
    stamps: dict[str, list[int]] = {key: [] for key in names.values()}
    for _, channel, message in reader.iter_messages(topics=list(names), log_time_order=True):
        stamps[names[channel.topic]].append(message.publish_time)
    return {key: np.asarray(values, dtype=np.int64) for key, values in stamps.items()}


def stream_topics(recorded: Mapping[str, str], overrides: Mapping[str, str] | None = None
                  ) -> dict[str, str]:
    """Topic name -> stream key of every exported stream: the contract's name, unless
    ``recorded`` (a file's ``star_topics`` record: the recorder's remapping) or ``overrides``
    (key -> name, for bags recorded by other tools) say otherwise."""
    unknown = sorted(set(overrides or {}) - set(st.STREAMS) - {st.EPISODE_STATUS})
    if unknown:
        raise ExportError(f"unknown stream keys {unknown}; the exported streams are "
                          f"{list(st.STREAMS)} (and {st.EPISODE_STATUS})")
    chosen = {key: (overrides or {}).get(key) or recorded.get(key) or topic(key).name
              for key in st.STREAMS}
    shared = sorted(key for key, name in chosen.items() if list(chosen.values()).count(name) > 1)
    if shared:
        raise ExportError(f"streams {shared} would all be read from one topic")
    return {name: key for key, name in chosen.items()}


def _read_statuses(reader, name: str, mcap_path: Path) -> list[EpisodeStatus]:
    """The recorded sim episode statuses on topic ``name``, in recorded order."""
    cls = message_class(topic(st.EPISODE_STATUS).msg_type)
    statuses = []
    for _, _, message in reader.iter_messages(topics=[name], log_time_order=True):
        try:
            statuses.append(decode_episode_status(deserialize_message(message.data, cls)))
        except (ContractError, ValueError) as exc:
            raise ExportError(f"{mcap_path}: {st.EPISODE_STATUS} message stamped "
                              f"{message.publish_time} ns: {exc}") from exc
    return statuses


def export_episode(mcap_path: str | Path, dataset_dir: str | Path,
                   settings: ExportSettings | None = None, *, progress: bool = True,
                   overwrite: bool = False, topics: Mapping[str, str] | None = None
                   ) -> EpisodeExport:
    """Export one recorded episode into ``dataset_dir/episodes/<name>.h5``; ``topics`` maps
    stream keys to the topic names they were recorded under, where neither the contract nor
    the file's ``star_topics`` record names them."""
    mcap_path = Path(mcap_path)
    settings = settings or ExportSettings.from_file()
    name = mcap_path.stem[:-2] if mcap_path.stem.endswith("_0") else mcap_path.stem
    target = Path(dataset_dir) / layout.EPISODES_DIR / f"{name}{layout.EPISODE_SUFFIX}"
    if target.exists() and not overwrite:
        raise ExportError(f"{target} exists (pass --overwrite to replace it)")
    if not is_finished(mcap_path):
        raise ExportError(f"{mcap_path} is unfinished (recorder crash?): run "
                          f"`star-recover {mcap_path.parent}` first")
    with open(mcap_path, "rb") as handle:
        reader = make_reader(handle)
        metadata = [(m.name, m.metadata) for m in reader.iter_metadata()]
        episode = last_record(metadata, EPISODE_RECORD) or {}
        recorded = last_record(metadata, TOPICS_RECORD) or {}
        names = stream_topics(recorded, topics)
        stamps = _read_stamps(reader, names)
        streams = {key: Stream(key, values, settings.max_age_s[key] * 1e9,
                               bounds_range=key not in st.LATCHED_STREAMS,
                               sets_phase=key in st.PHASE_STREAMS)
                   for key, values in stamps.items()}
        try:
            ticks, chosen = align(streams, CONTROL_RATE_HZ)
        except GapError as exc:
            silent = {key: name for name, key in names.items() if not len(stamps[key])}
            hint = ""
            if silent:
                recorded = sorted(c.topic for c in reader.get_summary().channels.values())
                hint = (f"; read {silent}, the file has {recorded} (a stream recorded under "
                        "another name: --topic KEY=NAME)")
            raise ExportError(f"{mcap_path}: {exc}{hint}{clock_hint(stamps)}") from exc
        status_topic = ((topics or {}).get(st.EPISODE_STATUS) or recorded.get(st.EPISODE_STATUS)
                        or topic(st.EPISODE_STATUS).name)
        try:
            origin = SimOrigin.from_statuses(_read_statuses(reader, status_topic, mcap_path),
                                             int(ticks[0]))
        except ValueError as exc:
            raise ExportError(f"{mcap_path}: {exc}") from exc
        wanted = {key: _frames_by_sample(indices) for key, indices in chosen.items()}
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(target.name + ".partial")
        decoder = FrameDecoder(settings.image_size)
        try:
            with h5py.File(partial, "w") as h5:
                sink = _EpisodeSink(h5, len(ticks), settings)
                ordinals: dict[str, int] = defaultdict(int)
                total = sum(len(w) for w in wanted.values())
                with tqdm(total=total, desc=f"export {name}", unit="msg", disable=not progress,
                          file=sys.stderr) as bar:
                    for _, channel, message in reader.iter_messages(topics=list(names),
                                                                    log_time_order=True):
                        key = names[channel.topic]
                        sample = ordinals[key]
                        ordinals[key] += 1
                        frames = wanted[key].get(sample)
                        if frames is None:
                            continue
                        try:
                            sink.put(key, frames, decoder.decode(key, message.data))
                        except ValueError as exc:
                            raise ExportError(
                                f"{mcap_path}: {key} message stamped {message.publish_time} ns "
                                f"(used by frame {int(frames[0])}): {exc}") from exc
                        bar.update()
                sink.finish(ticks, {key: stamps[key][chosen[key]] for key in chosen})
                h5.attrs.update({
                    "format": layout.FORMAT, "format_version": layout.FORMAT_VERSION,
                    "episode": name, "rate_hz": CONTROL_RATE_HZ,
                    "task": episode.get("task", ""), "operator": episode.get("operator", ""),
                    "outcome": episode.get("outcome", ""),
                    "instruction": episode.get("instruction", ""),
                    "source": str(mcap_path.resolve()),
                    "image_size": json.dumps(settings.image_size),
                    "state_dim_names": json.dumps(dim_names()),
                    **(origin.attributes() if origin else {})})
            os.replace(partial, target)
        except BaseException:
            partial.unlink(missing_ok=True)
            raise
    return EpisodeExport(name, target, len(ticks), (ticks[-1] - ticks[0]) / 1e9,
                         episode.get("outcome", ""))


def write_dataset_index(dataset_dir: str | Path, settings: ExportSettings) -> dict:
    """Rebuild ``dataset.json`` and ``norm_stats.json`` from every episode file."""
    dataset_dir = Path(dataset_dir)
    paths = episode_paths(dataset_dir)
    episodes = []
    for path in paths:
        with h5py.File(path, "r") as h5:
            origin = SimOrigin.from_attributes(h5.attrs)
            episodes.append({"file": str(path.relative_to(dataset_dir)),
                             "frames": int(h5[layout.TIMESTAMPS].shape[0]),
                             **{k: str(h5.attrs[k]) for k in ("episode", "task", "operator",
                                                              "outcome", "instruction")},
                             **(origin.index_entry() if origin else {})})
    index = {"format": layout.DATASET_FORMAT, "version": layout.FORMAT_VERSION,
             "rate_hz": CONTROL_RATE_HZ, "cameras": list(layout.CAMERA_NAMES),
             "image_size": settings.image_size, "state_dim_names": dim_names(),
             "frames": sum(e["frames"] for e in episodes), "episodes": episodes}
    (dataset_dir / layout.INDEX_FILE).write_text(json.dumps(index, indent=1) + "\n",
                                                 encoding="utf-8")
    if paths:
        write_norm_stats(dataset_dir / layout.NORM_STATS_FILE,
                         compute_norm_stats(read_state_action(p) for p in paths))
    return index


@cli_main("star-export")
def main(argv: Sequence[str] | None = None) -> int:
    """``star-export``: recorded episodes -> the HDF5 training dataset."""
    parser = argparse.ArgumentParser(
        prog="star_teleop export",
        description="Export recorded MCAP episodes to a 30 Hz HDF5 training dataset "
                    "(frames aligned as of each tick; docs/recording.md has the layout), or "
                    "with --format lerobot to a LeRobotDataset v3.0.")
    parser.add_argument("episodes", nargs="+", type=Path,
                        help="episode directories, .mcap files, or directories of episodes")
    parser.add_argument("-o", "--output", type=Path, required=True, help="dataset directory")
    parser.add_argument("--config", type=Path, default=None,
                        help="recorder.yaml with the export section (default: config/)")
    parser.add_argument("--format", choices=("hdf5", "lerobot"), default="hdf5",
                        help="hdf5: STAR's training dataset (default); lerobot: a "
                             "LeRobotDataset v3.0 (parquet, one MP4 per camera, meta/), "
                             "written as a whole into the new directory --output")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing episodes (lerobot: a previous LeRobot dataset)")
    parser.add_argument("--keep-going", action="store_true",
                        help="export the other episodes when one fails (still exits 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--topic", action="append", default=[], metavar="KEY=NAME",
                        help="the topic a stream was recorded under, e.g. "
                             "head_camera/image=/camera/head/image_raw (repeatable; episodes "
                             "from star-record name their remappings themselves)")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    malformed = [item for item in args.topic if "=" not in item]
    if malformed:
        parser.error(f"--topic takes KEY=NAME, got {malformed}")
    topics = dict(item.split("=", 1) for item in args.topic)
    try:
        stream_topics({}, topics)
    except ExportError as exc:
        parser.error(f"--topic: {exc}")
    settings = ExportSettings.from_file(args.config)
    files = [f for target in args.episodes for f in _find_episode_files(target)]
    if not files:
        print(f"no episode .mcap files under {[str(p) for p in args.episodes]}", file=sys.stderr)
        return 1
    if args.format == "lerobot":
        return _export_lerobot(args, files, settings, topics)
    failures = []
    for path in tqdm(files, desc="episodes", unit="ep", disable=args.no_progress or len(files) < 2,
                     file=sys.stderr):
        try:
            print(export_episode(path, args.output, settings, progress=not args.no_progress,
                                 overwrite=args.overwrite, topics=topics).summary())
        except (ExportError, OSError) as exc:
            failures.append(path)
            print(f"EXPORT FAILED: {exc}", file=sys.stderr)
            if not args.keep_going:
                break
    if args.output.is_dir():        # absent when the first episode failed before writing
        index = write_dataset_index(args.output, settings)
        print(f"dataset {args.output}: {len(index['episodes'])} episodes, "
              f"{index['frames']} frames")
    if failures:
        print(f"{len(failures)} episode(s) failed: {[str(p) for p in failures]}", file=sys.stderr)
        return 1
    return 0


def _export_lerobot(args: argparse.Namespace, files: list[Path], settings: ExportSettings,
                    topics: dict[str, str]) -> int:
    """Every episode -> a staging HDF5 dataset -> a LeRobotDataset v3.0 in ``args.output``
    (written beside it as ``.partial``, then renamed; nothing is left when it fails)."""
    from . import lerobot_format

    output = args.output
    if output.exists() and not (args.overwrite and lerobot_format.is_lerobot_dataset(output)):
        print(f"EXPORT FAILED: {output} exists ("
              + ("--overwrite replaces a previous LeRobot dataset only" if args.overwrite
                 else "pass --overwrite to replace a previous LeRobot dataset") + ")",
              file=sys.stderr)
        return 1
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{output.name}.", dir=output.parent) as tmp:
        staging, partial = Path(tmp) / "hdf5", Path(tmp) / "lerobot"
        failures = []
        for path in files:
            try:
                print(export_episode(path, staging, settings, progress=not args.no_progress,
                                     topics=topics).summary())
            except (ExportError, OSError) as exc:
                failures.append(path)
                print(f"EXPORT FAILED: {exc}", file=sys.stderr)
                if not args.keep_going:
                    return 1
        if len(failures) == len(files):
            return 1
        try:
            info = lerobot_format.write_lerobot_dataset(staging, partial)
            lerobot_format.replace_dataset(partial, output, overwrite=args.overwrite)
        except (ValueError, OSError) as exc:
            print(f"EXPORT FAILED: LeRobot dataset {output}: {exc}", file=sys.stderr)
            return 1
    print(f"LeRobot dataset {output}: {info['total_episodes']} episodes, "
          f"{info['total_frames']} frames, {info['total_tasks']} tasks (codebase_version "
          f"{info['codebase_version']})")
    if failures:
        print(f"{len(failures)} episode(s) failed: {[str(p) for p in failures]}", file=sys.stderr)
        return 1
    return 0


def _find_episode_files(target: Path) -> list[Path]:
    if target.is_dir() and not any(target.glob("*.mcap")):
        return [f for child in sorted(target.iterdir()) if child.is_dir()
                for f in episode_files(child)]
    return episode_files(target)


if __name__ == "__main__":
    raise SystemExit(main())
