"""Where everything lives in a STAR dataset (documented in the README; no ROS, no torch).

A dataset directory::

    dataset.json        index: format, rate, cameras, state dim names, one entry per episode
    norm_stats.json     normalization statistics of state, action and the relative action chunk
    episodes/<name>.h5  one HDF5 file per episode, T frames at 30 Hz

An episode file (every array has the frame axis first; frame k is tick ``timestamp_ns[k]``)::

    timestamp_ns                          (T,)  int64   tick time (clock of the header stamps)
    observation/images/<camera>           (T, H, W, 3) uint8 RGB (letterboxed to image_size)
    observation/state                     (T, 64) float32 absolute state (star_msgs_py.vectors)
    observation/tactile/<side>/force      (T, 268) float32 newtons, canonical taxel order
    observation/tactile/<side>/image      (T, 224, 224, 3) float32 star_msgs_py.taxels image
    action                                (T, 64) float32 absolute commanded action
    instruction                           (T,)  UTF-8 string, the instruction in force
    source_stamp_ns/<stream key>          (T,)  int64   stamp of the sample each frame used

File attributes: format, format_version, episode, rate_hz, task, operator, outcome,
instruction (the episode's last), source (the MCAP file), state_dim_names (JSON); a recording of
the sim also sim_task, seed, episode_start_ns, subtasks (JSON), subtask_sequence (``sim_origin``).
"""
from __future__ import annotations

from star_msgs_py.contract import CAMERAS, SIDES

FORMAT = "star-episode"
FORMAT_VERSION = 1
DATASET_FORMAT = "star-dataset"
INDEX_FILE = "dataset.json"
NORM_STATS_FILE = "norm_stats.json"
EPISODES_DIR = "episodes"
EPISODE_SUFFIX = ".h5"

TIMESTAMPS = "timestamp_ns"
STATE = "observation/state"
ACTION = "action"
INSTRUCTION = "instruction"
SOURCE_STAMPS = "source_stamp_ns"
CAMERA_NAMES: tuple[str, ...] = tuple(CAMERAS)


def image_key(camera: str) -> str:
    return f"observation/images/{camera}"


def tactile_force_key(side: str) -> str:
    return f"observation/tactile/{side}/force"


def tactile_image_key(side: str) -> str:
    return f"observation/tactile/{side}/image"


def source_stamp_key(stream: str) -> str:
    return f"{SOURCE_STAMPS}/{stream}"


__all__ = ["FORMAT", "FORMAT_VERSION", "DATASET_FORMAT", "INDEX_FILE", "NORM_STATS_FILE",
           "EPISODES_DIR", "EPISODE_SUFFIX", "TIMESTAMPS", "STATE", "ACTION", "INSTRUCTION",
           "SOURCE_STAMPS", "CAMERA_NAMES", "SIDES", "image_key", "tactile_force_key",
           "tactile_image_key", "source_stamp_key"]
