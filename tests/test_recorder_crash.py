"""Crash safety and write errors: kill -9 mid-episode then recover loses at most ~1 s; a file
size limit (real EFBIG from the OS) ends the episode cleanly with a readable file while the node
keeps serving; sealing works at every truncation point and cuts at a corrupt chunk."""
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from recorder_helpers import TrafficPublisher, call_trigger
from star_msgs_py.contract import TOPICS
from synthetic_episodes import full_episode_stamps, write_episode
from star_teleop.dataset.export import ExportError, export_episode
from star_teleop.recording.episode_metadata import (EPISODE_RECORD, STATS_RECORD, TOPICS_RECORD,
                                                    last_record, parse_stats_record)
from star_teleop.recording.recover import is_finished, recover_file, scan, seal
from star_teleop.recording.synthetic_traffic import SyntheticRobot

NS = 1_000_000_000


def read(path):
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        messages = [(c.topic, m) for _, c, m in reader.iter_messages(log_time_order=True)]
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    return summary, messages, metadata


def start_recorder(output: Path, log_dir: Path, *, file_size_limit: int | None = None, **params):
    """``star_teleop record`` as its own process (same ROS domain), optionally under RLIMIT_FSIZE."""
    args = [sys.executable, "-m", "star_teleop.record_node", "--ros-args",
            "-p", f"output_dir:={output}", "-p", "min_free_space_mb:=0.0", "-p", "task:=crash",
            *[x for k, v in params.items() for x in ("-p", f"{k}:={v}")]]

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))

    log = open(log_dir / "recorder.log", "w")
    env = dict(os.environ, ROS_LOG_DIR=str(log_dir))
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env,
                            preexec_fn=limit_file_size if file_size_limit else None)


def test_kill_9_mid_episode_then_recover_loses_at_most_about_one_second(ros, tmp_path):
    output = tmp_path / "episodes"
    recorder = start_recorder(output, tmp_path, flush_period_s=0.5)
    try:
        traffic = TrafficPublisher(ros, ["joint_states", "left_arm/ee_command", "head_camera/image"],
                                   SyntheticRobot(seed=2, image_scale=0.5))
        traffic.wait_for_recorder(timeout=60.0)
        started = call_trigger(ros, "recorder/start", timeout=60.0)
        assert started.success, started.message
        path = Path(started.message)
        traffic.publish(rounds=120, period_s=0.02)   # ~3 s
        last_sent = traffic.sent["joint_states"][-1].header.stamp
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
    assert not is_finished(path)
    with pytest.raises(ExportError, match=r"unfinished \(recorder crash\?\): run `star-recover"):
        export_episode(path, tmp_path / "dataset", progress=False)
    report = recover_file(path)
    assert not report.already_finished and report.message_count > 0
    summary, messages, metadata = read(path)
    assert summary.statistics.message_count == len(messages) == report.message_count
    last_kept = max(m.publish_time for topic, m in messages if topic == "/joint_states")
    lost_s = (last_sent.sec * NS + last_sent.nanosec - last_kept) / NS
    assert lost_s <= 1.0, f"lost {lost_s:.2f} s of /joint_states to kill -9"
    episode = last_record(metadata, EPISODE_RECORD)
    assert episode["outcome"] == "recovered" and episode["task"] == "crash"
    counters = parse_stats_record(last_record(metadata, STATS_RECORD))   # the last flush's, kept
    kept = {t: sum(1 for topic, _ in messages if topic == t) for t in counters}
    for topic, c in counters.items():
        assert c.written == kept[topic] and c.unaccounted() == 0 and not c.complete, (topic, c)
    assert counters["/joint_states"].received > 0
    assert last_record(metadata, TOPICS_RECORD)["joint_states"] == "/joint_states"   # for export
    with AnyReader([path.parent]) as reader:       # metadata.yaml rewritten for rosbag2 tools
        assert sum(1 for _ in reader.messages()) == len(messages)
    assert recover_file(path).already_finished


def test_file_size_limit_ends_the_episode_cleanly_and_the_node_keeps_serving(ros, tmp_path):
    output = tmp_path / "episodes"
    recorder = start_recorder(output, tmp_path, file_size_limit=16 << 20, flush_period_s=0.25)
    try:
        traffic = TrafficPublisher(ros, ["head_camera/image", "joint_states"],
                                   SyntheticRobot(seed=3, image_scale=1.0))
        traffic.wait_for_recorder(timeout=60.0)
        started = call_trigger(ros, "recorder/start", timeout=60.0)
        assert started.success, started.message
        traffic.publish(rounds=40, period_s=0.05)   # 40 x 3 MB images > 16 MB
        stop = call_trigger(ros, "recorder/stop")
        assert not stop.success
        assert "failed" in stop.message and "File too large" in stop.message, stop.message
        path = Path(started.message)
        summary, messages, metadata = read(path)          # a readable, finished file
        assert is_finished(path) and path.stat().st_size <= 16 << 20
        assert summary.statistics.message_count == len(messages) > 0
        episode = last_record(metadata, EPISODE_RECORD)
        assert episode["outcome"] == "failed" and "File too large" in episode["reason"]
        counters = parse_stats_record(last_record(metadata, STATS_RECORD))
        for topic, c in counters.items():    # received = written + dropped, written = in the file
            assert c.unaccounted() == 0 and c.complete, (topic, c)
            assert c.written == sum(1 for t, _ in messages if t == topic), (topic, c)
        assert counters[TOPICS["head_camera/image"].name].dropped_write_error > 0
        rosbag2 = yaml.safe_load(last_record(metadata, "rosbag2")["serialized_metadata"])
        assert rosbag2["message_count"] == len(messages)
        again = call_trigger(ros, "recorder/start")       # the node still serves
        assert again.success, again.message
        assert call_trigger(ros, "recorder/stop").success
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(timeout=30) == 0
    finally:
        if recorder.poll() is None:
            recorder.kill()
    log = (tmp_path / "recorder.log").read_text()
    assert "File too large" in log


@pytest.fixture(scope="module")
def finished_episode(tmp_path_factory):
    root = tmp_path_factory.mktemp("seal")
    path = write_episode(root, SyntheticRobot(seed=5, image_scale=0.2), full_episode_stamps(1.0))
    return path, read(path)[0].statistics.message_count


def test_seal_keeps_every_complete_chunk_at_any_truncation_point(finished_episode, tmp_path):
    source, total = finished_episode
    data = source.read_bytes()
    kept = []
    for fraction in (0.0005, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99):
        path = tmp_path / f"cut{fraction}" / "cut_0.mcap"
        path.parent.mkdir()
        path.write_bytes(data[:int(len(data) * fraction)])
        report = recover_file(path)
        summary, messages, _ = read(path)
        assert summary.statistics.message_count == len(messages) == report.message_count
        with AnyReader([path.parent]) as reader:   # an independent reader agrees
            assert sum(1 for _ in reader.messages()) == len(messages)
        kept.append(len(messages))
    assert kept == sorted(kept) and 0 <= kept[0] < kept[-1] < total


def test_seal_cuts_at_a_corrupt_chunk(finished_episode, tmp_path):
    source, total = finished_episode
    data = bytearray(source.read_bytes())
    units = scan(source).units
    chunks = [u for u in units if u.chunk_index is not None]
    victim = chunks[len(chunks) // 2].chunk_index
    data[victim.chunk_start_offset + victim.chunk_length - 10] ^= 0xFF  # inside its payload
    path = tmp_path / "corrupt_0.mcap"
    path.write_bytes(bytes(data[:-100]))
    report = seal(path)
    assert "corrupt record" in report.stop_reason
    _, messages, _ = read(path)
    expected = sum(n for u in units[:units.index(chunks[len(chunks) // 2])]
                   for n, _, _ in u.message_times.values())
    assert len(messages) == expected < total


def test_seal_gives_up_the_last_chunk_when_the_index_does_not_fit(finished_episode, tmp_path):
    source, _ = finished_episode
    data = source.read_bytes()
    path = tmp_path / "tight_0.mcap"
    path.write_bytes(data[:int(len(data) * 0.8)])
    good_end = scan(path).good_end
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({good_end + 64}, {good_end + 64}))\n"
            "from star_teleop.recording.recover import seal\n"
            f"print(seal('{path}').chunks_dropped_for_room)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert int(run.stdout.split()[-1]) >= 1
    assert is_finished(path) and path.stat().st_size <= good_end + 64
    summary, messages, _ = read(path)
    assert summary.statistics.message_count == len(messages)
