"""Read a ``star-export --format lerobot`` dataset with the Hugging Face stack LeRobot reads it
with, in a benchmark-only environment (never the project's .venv: lerobot pins another torch).

    python3 -m venv /tmp/lerobot_venv
    /tmp/lerobot_venv/bin/pip install "datasets>=4,<5" "pandas<3" pyarrow av
    # where it imports next to torch 2.13.0 (see the README): pip install --no-deps lerobot
    /tmp/lerobot_venv/bin/python bench/lerobot_read.py OUT/lerobot

Loads the frames with ``datasets.Dataset.from_parquet`` (as ``lerobot.datasets`` does), the
tasks with pandas (task text as the index), the episode table, and each video at every
episode's ``from_timestamp`` with PyAV; where ``lerobot`` imports, also ``LeRobotDataset``
itself (``root=`` the directory, a few frames). Prints what it checked; exits 1 on a mismatch.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    root = parser.parse_args().dataset
    import av
    import datasets
    import numpy as np
    import pandas as pd

    info = json.loads((root / "meta/info.json").read_text())
    videos = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    frames = datasets.Dataset.from_parquet(
        [str(p) for p in sorted((root / "data").glob("*/*.parquet"))])
    tasks = pd.read_parquet(root / "meta/tasks.parquet")
    episodes = datasets.Dataset.from_parquet(
        [str(p) for p in sorted((root / "meta/episodes").glob("*/*.parquet"))])
    problems = []
    if len(frames) != info["total_frames"] or len(episodes) != info["total_episodes"]:
        problems.append(f"{len(frames)} frames / {len(episodes)} episodes, info.json says "
                        f"{info['total_frames']} / {info['total_episodes']}")
    for key, feature in info["features"].items():
        if feature["dtype"] == "video":
            continue
        read = frames.features[key]
        length = getattr(read, "length", 1)
        if (read.feature.dtype if length != 1 else read.dtype) != feature["dtype"] or \
                [length] != feature["shape"]:
            problems.append(f"{key}: datasets reads {read}, info.json says {feature}")
    if sorted(tasks["task_index"]) != list(range(info["total_tasks"])):
        problems.append(f"tasks.parquet: {tasks}")
    frames.set_format("numpy")
    for episode in episodes:
        first = frames[episode["dataset_from_index"]]
        if int(first["episode_index"]) != episode["episode_index"] or int(first["frame_index"]):
            problems.append(f"episode {episode['episode_index']}: first row {first['index']}")
        if tasks.index[int(first["task_index"])] not in episode["tasks"]:
            problems.append(f"episode {episode['episode_index']}: task not in {episode['tasks']}")
        for key in videos:
            path = root / info["video_path"].format(
                video_key=key, chunk_index=episode[f"videos/{key}/chunk_index"],
                file_index=episode[f"videos/{key}/file_index"])
            start = episode[f"videos/{key}/from_timestamp"]
            with av.open(str(path)) as container:
                times = [f.time for f in container.decode(video=0)]
            if not np.isclose(times, start, atol=1e-4).any():
                problems.append(f"{key}: no frame at {start} s")
    print(f"datasets {datasets.__version__}, pandas {pd.__version__}: {len(frames)} frames, "
          f"{len(episodes)} episodes, {len(tasks)} tasks, {len(videos)} videos checked")
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except Exception as exc:       # lerobot absent or not importable here: say which
        print(f"lerobot not usable here ({type(exc).__name__}: {str(exc)[:120]})")
    else:
        dataset = LeRobotDataset("star/local", root=root, video_backend="pyav")
        for index in (0, len(dataset) - 1):
            item = dataset[index]
            print(f"LeRobotDataset[{index}]: " + ", ".join(
                f"{k} {tuple(v.shape)}" for k, v in item.items() if hasattr(v, "shape")))
    for problem in problems:
        print("MISMATCH:", problem)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
