"""30 Hz export: as-of alignment (no future leakage, loud gaps), frame contents against the
synthetic ground truth, the HDF5 layout, normalization statistics, and a ROS-free read-back."""
import json
import os
import subprocess
import sys
from dataclasses import replace

import h5py
import numpy as np
import pytest

from synthetic_episodes import START_NS, full_episode_stamps, write_episode
from star_msgs_py.contract import ACTION_HORIZON, SIDES, TOPICS
from star_msgs_py.taxels import default_layout
from star_teleop.dataset import layout
from star_msgs_py.episode_codec import EpisodeStatus, encode_episode_status
from star_teleop.dataset.alignment import GapError, Stream, align, as_of, common_phase_ns, tick_times
from star_teleop.dataset.export import ExportError, export_episode, write_dataset_index
from star_teleop.dataset.norm_stats import StatsAccumulator, compute_norm_stats
from star_teleop.dataset.settings import ExportSettings
from star_teleop.dataset.streams import STREAMS
from star_teleop.recording.synthetic_traffic import NS, SyntheticRobot

MS = 1_000_000


def stream(key, stamps, max_age_ms=100.0, bounds=True, sets_phase=False):
    return Stream(key, np.asarray(stamps, dtype=np.int64), max_age_ms * MS, bounds, sets_phase)


def test_as_of_picks_latest_at_or_before_and_never_a_future_sample():
    s = stream("cam", [0, 33 * MS, 66 * MS, 100 * MS, 100 * MS])
    ticks = np.array([0, 10 * MS, 33 * MS, 65 * MS, 99 * MS, 100 * MS, 150 * MS])
    np.testing.assert_array_equal(as_of(s, ticks), [0, 0, 1, 1, 2, 4, 4])


def test_as_of_handles_out_of_order_stamps():
    s = stream("cam", [30 * MS, 0, 60 * MS, 20 * MS])
    np.testing.assert_array_equal(as_of(s, np.array([0, 25 * MS, 59 * MS, 61 * MS])), [1, 3, 0, 2])


def test_gap_beyond_max_age_fails_loudly_with_stream_and_time():
    s = stream("left_wrist_camera/image", [0, 33 * MS, 400 * MS], max_age_ms=100)
    with pytest.raises(GapError, match=r"left_wrist_camera/image: gap at tick .* max age is 100.0"):
        as_of(s, np.arange(0, 400 * MS, 33 * MS))
    with pytest.raises(GapError, match="no sample at or before"):
        as_of(stream("x", [50 * MS]), np.array([0]))


def test_tick_range_spans_latest_start_to_last_sample_and_ignores_latched_streams():
    streams = {"a": stream("a", [10 * MS, 1000 * MS]), "b": stream("b", [40 * MS, 990 * MS]),
               "instruction": stream("instruction", [-5 * NS], bounds=False)}
    ticks = tick_times(streams, 30.0)
    assert ticks[0] == 40 * MS and ticks[-1] <= 1000 * MS and ticks[-1] > 1000 * MS - NS / 30
    assert len(ticks) == int((1000 - 40) * 30 / 1000) + 1
    np.testing.assert_allclose(np.diff(ticks), NS / 30, atol=1)


def sim_stamps(rate_hz, start_ms, end_ms, step_ms=2):
    """Stamps of a sim stream: due every 1/rate (integer ns, as the sim's runner), stamped at the
    end of the physics step the due time falls in."""
    period, step = int(round(NS / rate_hz)), step_ms * MS
    due = np.arange(int(np.ceil(start_ms * MS / period)), end_ms * MS // period + 1) * period
    return -(-due // step) * step


def test_ticks_sit_half_a_period_off_the_observation_phase_so_no_sample_repeats_or_skips():
    """Sim streams stamped up to one physics step late: a grid starting on a sample (the last
    stream start) took some samples twice and skipped the next (1 frame in 3 in star-collect
    data); half a period off their phase, every tick takes the next sample."""
    cams = {k: stream(k, sim_stamps(30, 1000, 10_000), sets_phase=True) for k in ("cam", "ee")}
    others = {"joints": stream("joints", sim_stamps(100, 320, 10_000), 50),
              "command": stream("command", np.arange(240, 10_000, 33) * MS + 5 * MS, 200)}
    ticks, chosen = align({**cams, **others}, 30.0)
    period = NS / 30
    start = max(s.stamps_ns[0] for s in (*cams.values(), *others.values()))
    assert start <= ticks[0] < start + period
    for key in cams:
        np.testing.assert_array_equal(np.diff(chosen[key]), 1, err_msg=key)
        age = ticks - cams[key].stamps_ns[chosen[key]]
        assert np.all(np.abs(age - period / 2) <= 2 * MS), key
    unphased = {k: Stream(k, s.stamps_ns, s.max_age_ns) for k, s in cams.items()}
    _, before = align({**unphased, **others}, 30.0)
    assert np.sum(np.diff(before["cam"]) == 0) > 50          # what the grid on a sample did


def test_common_phase_is_none_without_one():
    period = NS / 30
    assert common_phase_ns(sim_stamps(100, 0, 2000), period) is None        # another rate
    mixed = np.concatenate([sim_stamps(30, 0, 2000), sim_stamps(30, 0, 2000) + int(period / 2)])
    assert common_phase_ns(mixed, period) is None                          # two cameras, unsynced
    phase = common_phase_ns(sim_stamps(30, 0, 2000) + 10 * MS, period)
    assert abs((phase - 10 * MS - MS * 2 / 3 + period / 2) % period - period / 2) < 0.05 * MS


@pytest.fixture(scope="module")
def settings():
    return replace(ExportSettings.from_file(), image_size=None)


@pytest.fixture(scope="module")
def robot():
    return SyntheticRobot(seed=3, image_scale=0.1)


@pytest.fixture(scope="module")
def exported(tmp_path_factory, robot, settings):
    """A 2.5 s synthetic episode with every stream at its own phase, exported at native size."""
    root = tmp_path_factory.mktemp("export")
    phases = {key: (7 * k % 31) * MS for k, key in enumerate(STREAMS)}
    stamps = full_episode_stamps(2.5, phases)
    mcap = write_episode(root, robot, stamps)
    result = export_episode(mcap, root / "dataset", settings, progress=False)
    write_dataset_index(root / "dataset", settings)
    return root, stamps, result


def test_export_has_the_right_number_of_30hz_frames(exported):
    _, stamps, result = exported
    start = max(ts[0] for k, ts in stamps.items() if k != "instruction")
    end = max(ts[-1] for k, ts in stamps.items() if k != "instruction")
    assert result.frames == int(np.floor((end - start) * 30 / NS)) + 1
    with h5py.File(result.path) as h5:
        ticks = h5[layout.TIMESTAMPS][:]
    assert ticks[0] == start and len(ticks) == result.frames
    np.testing.assert_allclose(np.diff(ticks), NS / 30, atol=1)


def test_every_frame_uses_the_as_of_sample_of_every_stream(exported):
    _, stamps, result = exported
    with h5py.File(result.path) as h5:
        ticks = h5[layout.TIMESTAMPS][:]
        for key in STREAMS:
            used = h5[layout.source_stamp_key(key)][:]
            candidates = np.asarray(stamps[key])
            expected = [candidates[candidates <= t].max() for t in ticks]  # brute force
            np.testing.assert_array_equal(used, expected, err_msg=key)
            assert np.all(used <= ticks), f"{key} leaks a future sample"


def test_frame_contents_match_the_ground_truth(exported, robot):
    _, _, result = exported
    tactile = default_layout()
    with h5py.File(result.path) as h5:
        stamp = {key: h5[layout.source_stamp_key(key)][:] for key in STREAMS}
        state, action = h5[layout.STATE][:], h5[layout.ACTION][:]
        for k in range(0, result.frames, 7):
            for camera in layout.CAMERA_NAMES:
                pixels = h5[layout.image_key(camera)][k]
                np.testing.assert_array_equal(pixels,
                                              robot.image(camera, stamp[f"{camera}/image"][k]))
            for side in SIDES:
                forces = h5[layout.tactile_force_key(side)][k]
                np.testing.assert_array_equal(forces,
                                              robot.forces(side, stamp[f"{side}_hand/tactile"][k]))
                np.testing.assert_array_equal(h5[layout.tactile_image_key(side)][k],
                                              tactile.tactile_image(forces))
            for i, side in enumerate(SIDES):
                ee = slice(7 * i, 7 * i + 7)
                hand = slice(14 + 10 * i, 24 + 10 * i)
                np.testing.assert_allclose(
                    state[k, ee], robot.pose(f"{side}_arm/ee_pose", stamp[f"{side}_arm/ee_pose"][k]),
                    atol=1e-6)
                np.testing.assert_allclose(
                    state[k, hand], robot.hand(side, stamp["joint_states"][k], commanded=False),
                    atol=1e-6)
                np.testing.assert_allclose(
                    action[k, ee],
                    robot.pose(f"{side}_arm/ee_command", stamp[f"{side}_arm/ee_command"][k]),
                    atol=1e-6)
                np.testing.assert_allclose(
                    action[k, hand],
                    robot.hand(side, stamp[f"{side}_hand/joint_command"][k], commanded=True),
                    atol=1e-6)
        assert not state[:, 34:].any() and not action[:, 34:].any()
        assert set(h5[layout.INSTRUCTION].asstr()[:]) == {robot.message("instruction", 0).data}
        assert h5.attrs["format"] == layout.FORMAT and h5.attrs["outcome"] == "success"
        assert h5.attrs["task"] == "flip" and h5.attrs["operator"] == "tester"


def test_a_gap_beyond_max_age_fails_the_export_and_leaves_no_file(tmp_path, robot, settings):
    stamps = full_episode_stamps(2.0)
    cam = stamps["right_wrist_camera/image"]
    stamps["right_wrist_camera/image"] = [t for t in cam if not START_NS + NS < t < START_NS + NS * 1.3]
    mcap = write_episode(tmp_path, robot, stamps)
    with pytest.raises(ExportError, match=r"right_wrist_camera/image: gap at tick 33 \(t = 1\.100 s"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False)
    assert not list((tmp_path / "dataset").rglob("*.h5*"))


def test_a_nan_in_a_used_sample_fails_the_export_naming_it(tmp_path, robot, settings):
    stamps = full_episode_stamps(1.0)
    bad_stamp = stamps["left_arm/ee_pose"][10]
    bad = robot.message("left_arm/ee_pose", bad_stamp)
    bad.pose.position.x = float("nan")
    mcap = write_episode(tmp_path, robot, stamps, replace={("left_arm/ee_pose", bad_stamp): bad})
    with pytest.raises(ExportError, match=rf"left_arm/ee_pose message stamped {bad_stamp} ns .*NaN"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False)


def test_an_episode_without_instruction_fails_loudly(tmp_path, robot, settings):
    stamps = full_episode_stamps(1.0)
    del stamps["instruction"]
    mcap = write_episode(tmp_path, robot, stamps)
    with pytest.raises(ExportError, match=r"no samples at all on \['instruction'\]"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False)


HEAD, LEFT_WRIST = "head_camera/image", "left_wrist_camera/image"


def test_remapped_topics_export_from_the_recorders_topic_record(tmp_path, robot, settings):
    stamps = full_episode_stamps(1.0)
    mcap = write_episode(tmp_path, robot, stamps, renamed={HEAD: "/robot/head/image_raw"},
                         topics_record={HEAD: "/robot/head/image_raw"})
    result = export_episode(mcap, tmp_path / "dataset", settings, progress=False)
    assert result.frames >= 29


def test_a_stream_under_an_unknown_name_fails_naming_it_until_given(tmp_path, robot, settings):
    stamps = full_episode_stamps(1.0)
    mcap = write_episode(tmp_path, robot, stamps, renamed={HEAD: "/robot/head/image_raw"})
    with pytest.raises(ExportError, match=r"no samples at all on \['head_camera/image'\].*"
                                          r"/robot/head/image_raw.*--topic KEY=NAME"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False)
    result = export_episode(mcap, tmp_path / "dataset", settings, progress=False,
                            topics={HEAD: "/robot/head/image_raw"})
    assert result.frames >= 29
    with pytest.raises(ExportError, match=r"unknown stream keys \['head_cam'\]"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False, overwrite=True,
                       topics={"head_cam": "/x"})
    with pytest.raises(ExportError, match=r"would all be read from one topic"):
        export_episode(mcap, tmp_path / "dataset", settings, progress=False, overwrite=True,
                       topics={HEAD: TOPICS[LEFT_WRIST].name})


def test_norm_stats_cover_state_action_and_action_chunks(exported):
    root, _, result = exported
    stats = json.loads((root / "dataset" / layout.NORM_STATS_FILE).read_text())
    with h5py.File(result.path) as h5:
        state, action = h5[layout.STATE][:], h5[layout.ACTION][:]
    np.testing.assert_allclose(stats["state"]["mean"], state.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["action"]["q99"], np.quantile(action, 0.99, axis=0),
                               rtol=1e-5, atol=1e-6)
    chunks = np.concatenate([action[t:t + ACTION_HORIZON] for t in range(len(action))])
    assert stats["action_chunk"]["count"] == len(chunks)
    np.testing.assert_allclose(stats["action_chunk"]["std"], chunks.astype(np.float64).std(0), atol=1e-6)
    index = json.loads((root / "dataset" / layout.INDEX_FILE).read_text())
    assert index["frames"] == result.frames and index["episodes"][0]["file"] == \
        f"{layout.EPISODES_DIR}/synthetic.h5"


def test_reservoir_quantiles_stay_close_beyond_the_sample_size():
    rng = np.random.default_rng(0)
    rows = rng.normal(size=(450_000, 3))
    acc = StatsAccumulator(3)
    for part in np.array_split(rows, 9):
        acc.add(part)
    result = acc.result()
    np.testing.assert_allclose(result["mean"], rows.mean(0), atol=1e-9)
    np.testing.assert_allclose(result["q01"], np.quantile(rows, 0.01, axis=0), atol=0.03)
    with pytest.raises(ValueError, match="no rows"):
        compute_norm_stats([])


def test_cli_exports_without_torch_and_the_dataset_reads_without_ros(tmp_path, robot):
    """star-export runs with torch made unimportable; the dataset reads with rclpy unimportable."""
    write_episode(tmp_path / "episodes", robot, full_episode_stamps(1.0), name="ep_a")
    write_episode(tmp_path / "episodes", robot, full_episode_stamps(1.5), name="ep_b")
    env = dict(os.environ)
    export = subprocess.run(
        [sys.executable, "-c", "import sys; sys.modules['torch'] = None\n"
         "from star_teleop.dataset.export import main\n"
         f"sys.exit(main(['{tmp_path / 'episodes'}', '-o', '{tmp_path / 'dataset'}', "
         "'--no-progress']))"], env=env, capture_output=True, text=True, timeout=300)
    assert export.returncode == 0, export.stderr[-3000:]
    assert "2 episodes" in export.stdout
    read = subprocess.run(
        [sys.executable, "-c", "import sys; sys.modules['rclpy'] = None; sys.modules['torch'] = None\n"
         "from star_teleop.dataset.reader import episode_paths, open_episode, read_frame, load_index\n"
         "from star_teleop.dataset.norm_stats import load_norm_stats\n"
         f"root = '{tmp_path / 'dataset'}'\n"
         "stats = load_norm_stats(root + '/norm_stats.json')\n"
         "with open_episode(episode_paths(root)[0]) as ep:\n"
         "    f = read_frame(ep, 3)\n"
         "print(load_index(root)['frames'], f['observation/state'].shape, "
         "f['observation/images/head_camera'].shape, f['instruction'], stats['action']['mean'].shape)"],
        env=env, capture_output=True, text=True, timeout=120)
    assert read.returncode == 0, read.stderr[-3000:]
    # 1.0 s and 1.5 s of streams in one phase: ticks half a period off it, 30 + 45 frames
    assert read.stdout.split()[:3] == ["75", "(64,)", "(224,"], read.stdout


def status(seed, start_ns, stamp_ns, flags="00"):
    return encode_episode_status(EpisodeStatus(
        "multi_object_grasping", seed, ("grasp", "dispose"), tuple(f == "1" for f in flags),
        False, episode_start_ns=start_ns, stamp_ns=stamp_ns))


def test_a_sim_recording_exports_seed_episode_start_and_final_subtasks(tmp_path, robot, settings):
    """The recorded /star/episode_status names the episode; the latched status of the episode
    before the reset (stamped before the first frame) does not count."""
    stamps = full_episode_stamps(1.0)
    start = START_NS - NS // 10
    statuses = {START_NS - NS: status(6, START_NS - 20 * NS, START_NS - NS, "11")}
    statuses.update({START_NS + k * NS // 10: status(7, start, START_NS + k * NS // 10,
                                                     "10" if k > 4 else "00") for k in range(10)})
    stamps["episode/status"] = sorted(statuses)
    replace = {("episode/status", t): msg for t, msg in statuses.items()}
    mcap = write_episode(tmp_path, robot, stamps, replace=replace)
    result = export_episode(mcap, tmp_path / "dataset", settings, progress=False)
    with h5py.File(result.path) as h5:
        attrs = dict(h5.attrs)
    assert (attrs["seed"], attrs["episode_start_ns"], attrs["sim_task"]) == \
        (7, start, "multi_object_grasping")
    assert attrs["subtask_sequence"] == "10" and json.loads(attrs["subtasks"]) == ["grasp", "dispose"]
    entry = write_dataset_index(tmp_path / "dataset", settings)["episodes"][0]
    assert (entry["seed"], entry["episode_start_ns"], entry["subtask_sequence"]) == (7, start, "10")

    spanning = dict(statuses)
    spanning[START_NS + NS // 2 + 1] = status(8, START_NS + NS // 2, START_NS + NS // 2 + 1)
    stamps["episode/status"] = sorted(spanning)
    mcap = write_episode(tmp_path / "spans", robot, stamps,
                         replace={("episode/status", t): m for t, m in spanning.items()})
    with pytest.raises(ExportError, match="spans a sim reset: episode multi_object_grasping seed 8"):
        export_episode(mcap, tmp_path / "spans_dataset", settings, progress=False)
