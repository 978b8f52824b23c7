"""``star-export --format lerobot``: a LeRobotDataset v3.0 read back with pyarrow and PyAV
against the HDF5 export of the same episodes (frames, videos, tasks, episode index, stats),
and the CLI, which replaces an existing directory only if it is a LeRobot dataset."""
import json
from dataclasses import replace
from pathlib import Path

import av
import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

from synthetic_episodes import full_episode_stamps, write_episode
from star_msgs_py.contract import SIDES, TAXELS_PER_HAND
from star_msgs_py.vectors import dim_names
from star_teleop.dataset import layout
from star_teleop.dataset import lerobot_format as lr
from star_teleop.dataset.export import export_episode, main
from star_teleop.dataset.settings import ExportSettings
from star_teleop.recording.synthetic_traffic import SyntheticRobot

SECONDS = (1.0, 0.7)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two synthetic episodes exported to HDF5, then written as a LeRobot dataset."""
    root = tmp_path_factory.mktemp("lerobot")
    settings = ExportSettings.from_file()
    h5 = [export_episode(write_episode(root / "mcap", SyntheticRobot(seed=k, image_scale=0.1),
                                       full_episode_stamps(s), name=f"ep_{k}"),
                         root / "hdf5", settings, progress=False).path
          for k, s in enumerate(SECONDS)]
    info = lr.write_lerobot_dataset(root / "hdf5", root / "lerobot")
    assert info == json.loads((root / "lerobot" / lr.INFO_PATH).read_text())
    return root / "lerobot", h5


def _read(path: Path, key: str) -> np.ndarray:
    with h5py.File(path, "r") as f:
        return f[key].asstr()[:] if key == layout.INSTRUCTION else f[key][:]


def _decode(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Every frame of an MP4 (RGB) and its presentation time in seconds."""
    with av.open(str(path)) as container:
        frames = [(f.time, f.to_ndarray(format="rgb24")) for f in container.decode(video=0)]
    return np.array([t for t, _ in frames]), np.stack([f for _, f in frames])


def test_info_declares_v3_layout_and_every_feature(exported):
    root, h5 = exported
    info = json.loads((root / lr.INFO_PATH).read_text())
    frames = [len(_read(p, layout.TIMESTAMPS)) for p in h5]
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30
    assert (info["total_episodes"], info["total_frames"]) == (2, sum(frames))
    assert info["splits"] == {"train": "0:2"}
    features = info["features"]
    assert features["observation.state"]["names"] == dim_names()
    assert features["action"]["shape"] == [64]
    for side in SIDES:
        assert features[f"observation.tactile.{side}"] == {
            "dtype": "float32", "shape": [TAXELS_PER_HAND], "names": None}
    videos = [k for k, f in features.items() if f["dtype"] == "video"]
    assert sorted(videos) == sorted([lr.camera_key(c) for c in layout.CAMERA_NAMES]
                                    + [lr.tactile_video_key(s) for s in SIDES])
    for key in videos:
        path = root / info["video_path"].format(video_key=key, chunk_index=0, file_index=0)
        assert path.is_file(), key
        assert features[key]["info"]["video.codec"] == "h264"
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert features[key]["shape"] == [1]
    # the parquet columns are exactly the non-video features
    data = pq.read_table(root / info["data_path"].format(chunk_index=0, file_index=0))
    assert sorted(data.column_names) == sorted(k for k in features if k not in videos)


def test_frames_tasks_and_episodes_read_back_exactly(exported):
    root, h5 = exported
    data = pq.read_table(root / "data/chunk-000/file-000.parquet").to_pydict()
    episodes = pq.read_table(root / lr.EPISODES_PATH).to_pylist()
    tasks = pq.read_table(root / lr.TASKS_PATH).to_pydict()
    task_text = dict(zip(tasks["task_index"], tasks["__index_level_0__"]))
    assert data["index"] == list(range(len(data["index"])))
    for index, (episode, path) in enumerate(zip(episodes, h5)):
        with h5py.File(path) as f:
            rows = slice(episode["dataset_from_index"], episode["dataset_to_index"])
            assert episode["episode_index"] == index
            assert episode["length"] == f[layout.TIMESTAMPS].shape[0]
            assert episode["star/episode"] == f"ep_{index}"
            assert set(data["episode_index"][rows]) == {index}
            np.testing.assert_array_equal(data["frame_index"][rows], np.arange(episode["length"]))
            np.testing.assert_allclose(data["timestamp"][rows], np.arange(episode["length"]) / 30,
                                       atol=1e-6)
            np.testing.assert_array_equal(np.array(data["observation.state"][rows], np.float32),
                                          f[layout.STATE][:])
            np.testing.assert_array_equal(np.array(data["action"][rows], np.float32),
                                          f[layout.ACTION][:])
            for side in SIDES:
                np.testing.assert_array_equal(
                    np.array(data[f"observation.tactile.{side}"][rows], np.float32),
                    f[layout.tactile_force_key(side)][:])
            instructions = list(f[layout.INSTRUCTION].asstr()[:])
            assert [task_text[t] for t in data["task_index"][rows]] == instructions
            assert episode["tasks"] == list(dict.fromkeys(instructions))


def test_videos_hold_every_episode_at_its_time_span(exported):
    root, h5 = exported
    episodes = pq.read_table(root / lr.EPISODES_PATH).to_pylist()
    for camera in layout.CAMERA_NAMES:
        key = lr.camera_key(camera)
        times, frames = _decode(root / f"videos/{key}/chunk-000/file-000.mp4")
        assert len(frames) == sum(e["length"] for e in episodes)
        for episode, path in zip(episodes, h5):
            start = episode[f"videos/{key}/from_timestamp"]
            assert episode[f"videos/{key}/to_timestamp"] == pytest.approx(
                start + episode["length"] / 30)
            first = int(np.argmin(np.abs(times - start)))
            assert times[first] == pytest.approx(start, abs=1e-4)     # LeRobot's tolerance
            shown = frames[first:first + episode["length"]].astype(np.int16)
            own, other = (_read(p, layout.image_key(camera)).astype(np.int16)
                          for p in (path, h5[1 - episode["episode_index"]]))
            assert shown.shape == own.shape
            # lossy H.264 (4:2:0) on the synthetic random textures (outside the letterbox
            # padding): far nearer to the episode's own frames than to the other episode's
            # (another seed's texture)
            texture = (own[0] != other[0]).any(axis=-1)
            error = np.abs(shown - own)[:, texture].mean(axis=(1, 2))
            confusion = np.abs(shown - other[:1])[:, texture].mean(axis=(1, 2))
            assert error.max() < 0.5 * confusion.min(), (key, error.max(), confusion.min())
    for side in SIDES:
        key = lr.tactile_video_key(side)
        _, frames = _decode(root / f"videos/{key}/chunk-000/file-000.mp4")
        forces = np.concatenate([_read(p, layout.tactile_force_key(side)) for p in h5])
        np.testing.assert_array_equal(frames, lr.tactile_video_frame(forces))   # lossless


def test_stats_match_the_frames(exported):
    root, h5 = exported
    stats = json.loads((root / lr.STATS_PATH).read_text())
    state = np.concatenate([_read(p, layout.STATE) for p in h5]).astype(np.float64)
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(0), rtol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["q99"],
                               np.quantile(state, 0.99, axis=0), rtol=1e-6)
    assert stats["observation.state"]["count"] == [len(state)]
    head = stats[lr.camera_key("head_camera")]
    assert np.array(head["mean"]).shape == (3, 1, 1)
    assert 0.0 <= np.min(head["min"]) <= np.max(head["max"]) <= 1.0


def test_cli_writes_and_replaces_only_lerobot_datasets(exported, tmp_path):
    root, _ = exported
    mcap = write_episode(tmp_path / "mcap", SyntheticRobot(seed=3, image_scale=0.1),
                         full_episode_stamps(0.5), name="ep_x")
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("keep me")
    for extra in ([], ["--overwrite"]):
        assert main([str(mcap.parent), "-o", str(notes), "--format", "lerobot",
                     "--no-progress", *extra]) == 1
        assert (notes / "todo.txt").read_text() == "keep me"
    previous = tmp_path / "lerobot"
    lr.write_lerobot_dataset(root.parent / "hdf5", previous)
    assert main([str(mcap.parent), "-o", str(previous), "--format", "lerobot",
                 "--no-progress"]) == 1
    assert json.loads((previous / lr.INFO_PATH).read_text())["total_episodes"] == 2
    assert main([str(mcap.parent), "-o", str(previous), "--format", "lerobot", "--no-progress",
                 "--overwrite"]) == 0
    info = json.loads((previous / lr.INFO_PATH).read_text())
    assert (info["total_episodes"], info["total_frames"]) == (1, 15)     # 0.5 s at 30 Hz
    episodes = pq.read_table(previous / lr.EPISODES_PATH).to_pylist()
    assert [e["star/episode"] for e in episodes] == ["ep_x"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging


def test_image_stats_equal_numpy_over_the_pixels():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (6, 5, 7, 3), dtype=np.uint8)
    frames[..., 2] //= 9                                          # another distribution
    stats, pixels = lr.image_stats(frames, 6), frames.reshape(-1, 3) / 255.0
    expected = {"min": pixels.min(0), "max": pixels.max(0), "mean": pixels.mean(0),
                "std": pixels.std(0), **{f"q{round(q * 100):02d}": np.quantile(pixels, q, axis=0)
                                          for q in lr.QUANTILES}}
    for key, value in expected.items():
        np.testing.assert_allclose(np.ravel(stats[key]), value, atol=1e-12, err_msg=key)
    assert stats["count"] == [6]


def test_a_failed_episode_leaves_no_dataset_and_no_staging(tmp_path):
    stamps = full_episode_stamps(0.5)
    del stamps["left_hand/tactile"]                     # a stream that never came
    mcap = write_episode(tmp_path / "mcap", SyntheticRobot(seed=4, image_scale=0.1), stamps,
                         name="ep_gap")
    out = tmp_path / "out" / "lerobot"
    assert main([str(mcap.parent), "-o", str(out), "--format", "lerobot", "--no-progress"]) == 1
    assert list((tmp_path / "out").iterdir()) == []


def test_episodes_of_two_image_sizes_are_refused(exported, tmp_path):
    root, h5 = exported
    mixed = tmp_path / "hdf5"
    (mixed / layout.EPISODES_DIR).mkdir(parents=True)
    (mixed / layout.EPISODES_DIR / "a.h5").write_bytes(h5[0].read_bytes())
    small = replace(ExportSettings.from_file(), image_size=(64, 48))
    export_episode(write_episode(tmp_path / "mcap", SyntheticRobot(seed=5, image_scale=0.1),
                                 full_episode_stamps(0.3), name="b"), mixed, small, progress=False)
    with pytest.raises(ValueError, match="head_camera frames are"):
        lr.write_lerobot_dataset(mixed, tmp_path / "out")
