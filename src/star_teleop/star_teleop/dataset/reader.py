"""Read a STAR dataset with h5py and numpy only (no ROS, no torch): what a training data
loader needs. Open one ``h5py.File`` per worker process; frames are independent reads."""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

from . import layout


def episode_paths(dataset_dir: str | Path) -> list[Path]:
    """The dataset's episode files, sorted by name."""
    return sorted((Path(dataset_dir) / layout.EPISODES_DIR).glob(f"*{layout.EPISODE_SUFFIX}"))


def load_index(dataset_dir: str | Path) -> dict:
    """The dataset's ``dataset.json``."""
    return json.loads((Path(dataset_dir) / layout.INDEX_FILE).read_text(encoding="utf-8"))


def dataset_tasks(dataset_dir: str | Path) -> list[str]:
    """The tasks of the dataset's episodes (``dataset.json``), sorted, each once; [] for a
    directory without ``dataset.json``."""
    if not (Path(dataset_dir) / layout.INDEX_FILE).is_file():
        return []
    return sorted({str(e["task"]) for e in load_index(dataset_dir)["episodes"] if e.get("task")})


def open_episode(path: str | Path) -> h5py.File:
    """An episode file, read-only, after checking its format."""
    handle = h5py.File(path, "r")
    if handle.attrs.get("format") != layout.FORMAT:
        handle.close()
        raise ValueError(f"{path} is not a {layout.FORMAT} file")
    if int(handle.attrs["format_version"]) > layout.FORMAT_VERSION:
        handle.close()
        raise ValueError(f"{path} has format version {handle.attrs['format_version']}, this "
                         f"reader knows up to {layout.FORMAT_VERSION}")
    return handle


class EpisodeFiles:
    """Episode files opened on first use and kept open, per process: ``files[e]`` is episode
    ``e``'s handle. A DataLoader worker (forked or unpickled) opens its own, since h5py handles
    do not cross process boundaries."""

    def __init__(self, paths: Sequence[str | Path]):
        self.paths = list(paths)
        self._open: dict[int, h5py.File] = {}
        self._pid = os.getpid()

    def __getitem__(self, episode: int) -> h5py.File:
        if os.getpid() != self._pid:
            self._open, self._pid = {}, os.getpid()
        if episode not in self._open:
            self._open[episode] = open_episode(self.paths[episode])
        return self._open[episode]

    def __getstate__(self) -> dict:
        return {"paths": self.paths, "_open": {}, "_pid": None}


def read_frame(episode: h5py.File, k: int) -> dict[str, np.ndarray | str]:
    """Every array of frame ``k`` by its layout key, plus the instruction text."""
    frame: dict[str, np.ndarray | str] = {
        layout.TIMESTAMPS: episode[layout.TIMESTAMPS][k],
        layout.STATE: episode[layout.STATE][k],
        layout.ACTION: episode[layout.ACTION][k],
        layout.INSTRUCTION: episode[layout.INSTRUCTION].asstr()[k],
    }
    for camera in layout.CAMERA_NAMES:
        frame[layout.image_key(camera)] = episode[layout.image_key(camera)][k]
    for side in layout.SIDES:
        frame[layout.tactile_force_key(side)] = episode[layout.tactile_force_key(side)][k]
        frame[layout.tactile_image_key(side)] = episode[layout.tactile_image_key(side)][k]
    return frame


def read_state_action(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The whole (T, 64) state and action arrays of one episode file."""
    with open_episode(path) as episode:
        return episode[layout.STATE][:], episode[layout.ACTION][:]
