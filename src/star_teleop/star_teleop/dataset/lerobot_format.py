"""A STAR HDF5 dataset as a LeRobotDataset v3.0 (``star-export --format lerobot``).

LeRobot's v3.0 layout, as its ``lerobot.datasets`` code reads it: tabular frames in Parquet
(``data/chunk-CCC/file-FFF.parquet``), one MP4 per camera holding every episode one after the
other (``videos/<key>/chunk-CCC/file-FFF.mp4``), and metadata: ``meta/info.json`` (schema, fps,
path templates), ``meta/stats.json`` (normalization statistics), ``meta/tasks.parquet`` (task
text -> ``task_index``) and ``meta/episodes/chunk-000/file-000.parquet`` (per episode: length,
tasks, its rows in the data file and its time span in each video). Episode boundaries live in
the metadata, not in file names. Here every table is one file (chunk 000, file 000).

STAR's extra streams are extra features: the hands' forces (268 taxels, newtons, exact) as
``observation.tactile.<side>``, and the tactile images as video features
``observation.images.tactile_<side>``, stored losslessly (H.264 RGB, qp 0) as 8-bit images:
presence and contact as 0/255, force scaled by the taxel layout's saturation force. The STAR
policy builds its float tactile image from the forces (``taxels.tactile_image``), which this
format keeps exactly. The task of a frame is the instruction in force at its tick.
"""
from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from star_msgs_py.contract import CONTROL_RATE_HZ, SIDES, TAXELS_PER_HAND
from star_msgs_py.taxels import default_layout
from star_msgs_py.vectors import dim_names

from . import layout
from .reader import episode_paths, open_episode

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "star_bimanual_tactile"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
STATE_KEY = "observation.state"
ACTION_KEY = "action"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
_IMAGE_STATS_FRAMES = 100       # per episode and video, evenly spaced (as LeRobot samples)
_INDEX_FEATURES = ("frame_index", "episode_index", "index", "task_index")


def camera_key(camera: str) -> str:
    return f"observation.images.{camera}"


def tactile_video_key(side: str) -> str:
    return f"observation.images.tactile_{side}"


def tactile_force_key(side: str) -> str:
    return f"observation.tactile.{side}"


def tactile_video_frame(forces: np.ndarray) -> np.ndarray:
    """(..., 224, 224, 3) uint8 tactile image(s) from (..., 268) forces: presence and contact
    channels 0/255, force channel ``force / sensor.saturation_n`` in 0..255."""
    taxels = default_layout()
    image = taxels.tactile_image(forces)
    image[..., 2] /= taxels.sensor.saturation_n
    return np.rint(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)


class _Video:
    """One MP4 holding every episode of one video feature, frame k at k / fps."""

    def __init__(self, path: Path, width: int, height: int, *, lossless: bool) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(path), mode="w")
        if lossless:
            self.stream = self.container.add_stream("libx264rgb", rate=int(CONTROL_RATE_HZ))
            self.stream.pix_fmt, self.stream.options = "rgb24", {"qp": "0", "preset": "veryfast"}
        else:
            self.stream = self.container.add_stream("libx264", rate=int(CONTROL_RATE_HZ))
            # 4:2:0 needs even sizes; an odd letterbox size keeps full chroma
            even = width % 2 == 0 and height % 2 == 0
            self.stream.pix_fmt = "yuv420p" if even else "yuv444p"
            self.stream.options = {"crf": "18", "preset": "veryfast", "g": "2"}
        self.stream.width, self.stream.height = width, height
        self.stream.time_base = Fraction(1, int(CONTROL_RATE_HZ))
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self.frames
        for packet in self.stream.encode(frame):
            self.container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()


def video_info(path: Path) -> dict:
    """The ``info`` LeRobot keeps per video feature, read from the written file."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return {"video.height": stream.height, "video.width": stream.width,
                "video.codec": stream.codec_context.name, "video.pix_fmt": stream.pix_fmt,
                "video.is_depth_map": False, "video.fps": int(CONTROL_RATE_HZ),
                "video.channels": 3, "has_audio": False}


def vector_stats(values: np.ndarray) -> dict[str, list]:
    """min, max, mean, std, count and quantiles over the frame axis (LeRobot's stats keys)."""
    values = np.asarray(values, dtype=np.float64)
    stats = {"min": values.min(0), "max": values.max(0), "mean": values.mean(0),
             "std": values.std(0), "count": np.array([len(values)])}
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = np.quantile(values, q, axis=0)
    return {k: np.atleast_1d(v).tolist() for k, v in stats.items()}


def image_stats(frames: np.ndarray, count: int) -> dict[str, list]:
    """Per-channel stats of (N, H, W, 3) uint8 frames in [0, 1], shaped (3, 1, 1) as LeRobot's;
    exact (``np.quantile``'s linear interpolation) from each channel's 256-bin histogram."""
    shaped: dict[str, list[float]] = {}
    for channel in range(3):
        counts = np.bincount(frames[..., channel].ravel(), minlength=256).astype(np.float64)
        values, total = np.arange(256) / 255.0, counts.sum()
        cumulative = np.cumsum(counts)

        def nth(i: float) -> float:                      # the i-th smallest pixel value
            return values[np.searchsorted(cumulative, i, side="right")]

        mean = float(counts @ values / total)
        channel_stats = {"min": nth(0), "max": nth(total - 1), "mean": mean,
                         "std": float(np.sqrt(counts @ (values - mean) ** 2 / total))}
        for q in QUANTILES:
            position = q * (total - 1)
            low, high = nth(np.floor(position)), nth(np.ceil(position))
            channel_stats[f"q{round(q * 100):02d}"] = low + (high - low) * (position % 1)
        for key, value in channel_stats.items():
            shaped.setdefault(key, []).append(float(value))
    stats = {k: np.reshape(v, (3, 1, 1)).tolist() for k, v in shaped.items()}
    stats["count"] = [count]
    return stats


def _feature(dtype: str, shape: Sequence[int], names) -> dict:
    return {"dtype": dtype, "shape": list(shape), "names": names}


def _arrow_type(dtype: str, shape: Sequence[int]) -> pa.DataType:
    value = pa.from_numpy_dtype(np.dtype(dtype))
    return value if tuple(shape) == (1,) else pa.list_(value, shape[0])


def _hf_feature(feature: dict) -> dict:
    """The Hugging Face ``datasets`` feature a LeRobot (non-video) feature is read as."""
    value = {"dtype": feature["dtype"], "_type": "Value"}
    if feature["shape"] == [1]:
        return value
    return {"feature": value, "length": feature["shape"][0], "_type": "Sequence"}


@dataclass
class _Episode:
    name: str
    frames: int
    state: np.ndarray
    action: np.ndarray
    forces: dict[str, np.ndarray]
    tasks: list[str]
    attrs: dict


def _read_episode(path: Path) -> _Episode:
    with open_episode(path) as h5:
        attrs = {k: (v if isinstance(v, str) else str(v)) for k, v in h5.attrs.items()}
        instruction = [str(s) for s in h5[layout.INSTRUCTION].asstr()[:]]
        fallback = attrs.get("instruction") or attrs.get("task") or ""
        return _Episode(attrs.get("episode", path.stem), int(h5[layout.TIMESTAMPS].shape[0]),
                        h5[layout.STATE][:].astype(np.float32),
                        h5[layout.ACTION][:].astype(np.float32),
                        {s: h5[layout.tactile_force_key(s)][:].astype(np.float32)
                         for s in SIDES},
                        [text or fallback for text in instruction], attrs)


def _features(image_shapes: dict[str, tuple[int, ...]]) -> dict[str, dict]:
    """Every feature of ``info.json``, videos with their (H, W, 3) shape."""
    names, size = dim_names(), default_layout().image_size
    features = {STATE_KEY: _feature("float32", (len(names),), names),
                ACTION_KEY: _feature("float32", (len(names),), names)}
    for side in SIDES:
        features[tactile_force_key(side)] = _feature("float32", (TAXELS_PER_HAND,), None)
    shapes = {camera_key(c): image_shapes[c] for c in layout.CAMERA_NAMES}
    shapes.update({tactile_video_key(s): (size, size, 3) for s in SIDES})
    for key, shape in shapes.items():
        features[key] = _feature("video", shape, ["height", "width", "channels"])
    features["timestamp"] = _feature("float32", (1,), None)
    for key in _INDEX_FEATURES:
        features[key] = _feature("int64", (1,), None)
    return features


def write_lerobot_dataset(hdf5_dir: str | Path, output: str | Path) -> dict:
    """Write the HDF5 dataset ``hdf5_dir`` (``star-export``'s) as a LeRobotDataset v3.0 in
    ``output`` (a new directory); returns its ``info.json``."""
    hdf5_dir, output = Path(hdf5_dir), Path(output)
    paths = episode_paths(hdf5_dir)
    if not paths:
        raise ValueError(f"{hdf5_dir}: no episode files to convert")
    with open_episode(paths[0]) as h5:
        image_shapes = {c: tuple(h5[layout.image_key(c)].shape[1:]) for c in layout.CAMERA_NAMES}
    features = _features(image_shapes)
    videos = {k: tuple(f["shape"]) for k, f in features.items() if f["dtype"] == "video"}
    tabular = {k: f for k, f in features.items() if f["dtype"] != "video"}
    schema = pa.schema([(k, _arrow_type(f["dtype"], f["shape"])) for k, f in tabular.items()],
                       metadata={"huggingface": json.dumps({"info": {"features": {
                           k: _hf_feature(f) for k, f in tabular.items()}}})})

    output.mkdir(parents=True)
    tactile = {tactile_video_key(s) for s in SIDES}
    writers = {key: _Video(output / _video_path(key), shape[1], shape[0], lossless=key in tactile)
               for key, shape in videos.items()}
    data_path = output / DATA_PATH.format(chunk_index=0, file_index=0)
    data_path.parent.mkdir(parents=True)
    tasks: dict[str, int] = {}
    episodes, columns = [], {k: [] for k in tabular}
    samples: dict[str, list[np.ndarray]] = {key: [] for key in videos}
    total = 0
    try:
        with pq.ParquetWriter(data_path, schema, compression="zstd") as data:
            for index, path in enumerate(paths):
                ep = _read_episode(path)
                task_index = np.array([tasks.setdefault(t, len(tasks)) for t in ep.tasks])
                frame_index = np.arange(ep.frames)
                rows = {STATE_KEY: ep.state, ACTION_KEY: ep.action,
                        **{tactile_force_key(s): ep.forces[s] for s in SIDES},
                        "timestamp": (frame_index / CONTROL_RATE_HZ).astype(np.float32),
                        "frame_index": frame_index, "episode_index": np.full(ep.frames, index),
                        "index": total + frame_index, "task_index": task_index}
                data.write_table(pa.table({k: _column(v, schema.field(k).type)
                                           for k, v in rows.items()}, schema=schema))
                for key, values in rows.items():
                    columns[key].append(values)
                spans = _write_videos(path, ep, writers, samples)
                episodes.append({
                    "episode_index": index, "tasks": list(dict.fromkeys(ep.tasks)),
                    "length": ep.frames, "data/chunk_index": 0, "data/file_index": 0,
                    "dataset_from_index": total, "dataset_to_index": total + ep.frames,
                    **{f"videos/{key}/{field}": value for key, span in spans.items()
                       for field, value in span.items()},
                    "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                    "star/episode": ep.name, "star/task": ep.attrs.get("task", ""),
                    "star/outcome": ep.attrs.get("outcome", ""),
                    "star/source": ep.attrs.get("source", "")})
                total += ep.frames
    finally:
        for writer in writers.values():
            writer.close()
    for key in videos:
        features[key]["info"] = video_info(output / _video_path(key))

    stats = {key: vector_stats(np.concatenate(values)) for key, values in columns.items()}
    stats.update({key: image_stats(np.concatenate(frames), total)
                  for key, frames in samples.items()})
    _write_json(output / STATS_PATH, stats)
    _write_tasks(output / TASKS_PATH, tasks)
    (output / EPISODES_PATH).parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(episodes), output / EPISODES_PATH)
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": ROBOT_TYPE,
            "total_episodes": len(episodes), "total_frames": total, "total_tasks": len(tasks),
            "chunks_size": 1000, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": int(CONTROL_RATE_HZ), "splits": {"train": f"0:{len(episodes)}"},
            "data_path": DATA_PATH, "video_path": VIDEO_PATH, "features": features}
    _write_json(output / INFO_PATH, info)
    return info


def _write_videos(path: Path, ep: _Episode, writers: dict[str, _Video],
                  samples: dict[str, list[np.ndarray]]) -> dict[str, dict]:
    """Append one episode's frames to every video; its span in each, and stat samples."""
    spans = {key: {"chunk_index": 0, "file_index": 0,
                   "from_timestamp": writer.frames / CONTROL_RATE_HZ}
             for key, writer in writers.items()}
    picked = np.unique(np.linspace(0, ep.frames - 1, min(ep.frames, _IMAGE_STATS_FRAMES))
                       .round().astype(int))
    with open_episode(path) as h5:
        for camera in layout.CAMERA_NAMES:
            key, images = camera_key(camera), h5[layout.image_key(camera)]
            size = (writers[key].stream.height, writers[key].stream.width, 3)
            if images.shape[1:] != size:
                raise ValueError(f"{path}: {camera} frames are {images.shape[1:]}, the dataset's "
                                 f"first episode has {size} (export with one image_size)")
            for k in range(ep.frames):
                writers[key].write(images[k])
            samples[key].append(images[picked])
    for side in SIDES:
        key = tactile_video_key(side)
        for start in range(0, ep.frames, 64):
            for frame in tactile_video_frame(ep.forces[side][start:start + 64]):
                writers[key].write(frame)
        samples[key].append(tactile_video_frame(ep.forces[side][picked]))
    for key, writer in writers.items():
        spans[key]["to_timestamp"] = writer.frames / CONTROL_RATE_HZ
    return spans


def _video_path(key: str) -> str:
    return VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0)


def _column(values: np.ndarray, kind: pa.DataType) -> pa.Array:
    if values.ndim == 1:
        return pa.array(values, type=kind)
    flat = pa.array(np.ascontiguousarray(values).ravel(), type=kind.value_type)
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def _write_tasks(path: Path, tasks: dict[str, int]) -> None:
    """``tasks.parquet`` as LeRobot writes it with pandas: the task text is the (unnamed)
    index, ``task_index`` the column; the pandas schema metadata makes pandas restore the index."""
    index = "__index_level_0__"
    pandas_meta = {"index_columns": [index], "column_indexes": [], "columns": [
        {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
         "numpy_type": "int64", "metadata": None},
        {"name": None, "field_name": index, "pandas_type": "unicode", "numpy_type": "object",
         "metadata": None}], "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.3.3"}
    schema = pa.schema([("task_index", pa.int64()), (index, pa.string())],
                       metadata={"pandas": json.dumps(pandas_meta)})
    pq.write_table(pa.table({"task_index": list(tasks.values()), index: list(tasks)},
                            schema=schema), path)


def _write_json(path: Path, value: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, indent=4) + "\n", encoding="utf-8")


def is_lerobot_dataset(path: str | Path) -> bool:
    """Whether ``path`` holds a LeRobot dataset (a ``meta/info.json`` with a codebase version)."""
    try:
        info = json.loads((Path(path) / INFO_PATH).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(info, dict) and "codebase_version" in info


def replace_dataset(partial: Path, output: Path, *, overwrite: bool) -> None:
    """Move the finished ``partial`` to ``output``; an existing ``output`` is replaced only
    with ``overwrite`` and only when it is itself a LeRobot dataset (never a user's folder)."""
    if output.exists():
        if not overwrite or not is_lerobot_dataset(output):
            raise FileExistsError(f"{output} exists")
        shutil.rmtree(output)
    os.replace(partial, output)
