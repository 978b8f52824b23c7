"""Every message the recorder core receives is accounted for: received = written + dropped in
the recorder, per topic, on every path (stop with a full queue, discard, a real write error from
the OS, a crash sealed by star-recover), in the result and in the file; a failed episode's record
keeps one clock; a crashed episode keeps the counters of the recorder's last flush. ROS-free:
bytes in, MCAP files out."""
import resource
import shutil
import signal
import time

import pytest
from mcap.reader import make_reader
from rclpy.serialization import serialize_message

from star_msgs_py.contract import TOPICS
from star_teleop.recording.episode_metadata import (EPISODE_RECORD, STATS_RECORD, EpisodeInfo,
                                                    TopicCounters, last_record, parse_stats_record,
                                                    recovered_counters)
from star_teleop.recording.episode_writer import RecordedTopic
from star_teleop.recording.message_definitions import message_definition
from star_teleop.recording.recorder import EpisodeRecorder
from star_teleop.recording.recover import metadata_records, recover_file, scan
from star_teleop.recording.settings import RecorderSettings
from star_teleop.recording.synthetic_traffic import SyntheticRobot

KEYS = ("joint_states", "head_camera/image")
START_NS = 5_000_000_000          # a sim-time-like clock, far from the wall clock


def make_recorder(tmp_path, **settings):
    topics = [RecordedTopic(TOPICS[k].name, message_definition(TOPICS[k].msg_type), key=k)
              for k in KEYS]
    values = {"output_dir": str(tmp_path / "episodes"), "min_free_space_mb": 0.0, **settings}
    return EpisodeRecorder(topics, RecorderSettings(**values))


class Traffic:
    """Serialized messages of both topics, stamped on the episode's clock."""

    def __init__(self, image_scale=0.2):
        robot = SyntheticRobot(seed=4, image_scale=image_scale)
        self.data = {k: serialize_message(robot.message(k, START_NS)) for k in KEYS}
        self.t_ns = START_NS

    def offer(self, recorder, rounds, pause_s=0.0):
        for _ in range(rounds):
            self.t_ns += 10_000_000
            for index, key in enumerate(KEYS):
                recorder.offer(index, self.data[key], self.t_ns)
            if pause_s:
                time.sleep(pause_s)


def file_contents(path):
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        counts = {}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    return counts, metadata


def assert_accounted(counters, in_file=None):
    for topic, c in counters.items():
        assert c.received > 0 and c.unaccounted() == 0, (topic, c)
        if in_file is not None:
            assert c.written == in_file.get(topic, 0), (topic, c, in_file)


def test_stop_with_a_full_queue_counts_every_message(tmp_path):
    recorder = make_recorder(tmp_path, queue_max_mb=0.2)
    episode = recorder.start(EpisodeInfo(task="t"), START_NS)
    Traffic(image_scale=0.5).offer(recorder, 300)      # faster than the writer: the queue fills
    result = recorder.stop(START_NS + 4_000_000_000)
    assert sum(c.dropped_queue_full for c in result.counters.values()) > 0
    in_file, metadata = file_contents(episode.path)
    assert_accounted(result.counters, in_file)
    assert parse_stats_record(last_record(metadata, STATS_RECORD)) == result.counters


def test_discard_counts_every_message(tmp_path):
    recorder = make_recorder(tmp_path)
    episode = recorder.start(EpisodeInfo(task="t"), START_NS)
    Traffic().offer(recorder, 50)
    result = recorder.discard(START_NS + 1_000_000_000)
    assert result.deleted and not episode.path.exists()
    assert_accounted(result.counters)


@pytest.fixture
def file_size_limit():
    """Lower this process's soft RLIMIT_FSIZE (writes past it fail with EFBIG); restored after."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    def limit(size):
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, hard))
    yield limit
    resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    signal.signal(signal.SIGXFSZ, previous)


def test_a_write_error_counts_what_the_disk_never_got_and_keeps_one_clock(tmp_path,
                                                                         file_size_limit):
    recorder = make_recorder(tmp_path, chunk_size_mb=0.25, flush_period_s=10.0)
    episode = recorder.start(EpisodeInfo(task="t"), START_NS)
    traffic = Traffic(image_scale=0.5)
    file_size_limit(episode.path.stat().st_size + (2 << 20))
    deadline = time.monotonic() + 60.0
    while recorder.last_result is None and time.monotonic() < deadline:
        traffic.offer(recorder, 5)
        time.sleep(0.005)
    result = recorder.last_result
    assert result is not None and result.outcome == "failed", "no write error within 60 s"
    assert "File too large" in result.reason and result.readable
    assert sum(c.dropped_write_error for c in result.counters.values()) > 0
    in_file, metadata = file_contents(episode.path)
    assert_accounted(result.counters, in_file)
    assert parse_stats_record(last_record(metadata, STATS_RECORD)) == result.counters
    record = last_record(metadata, EPISODE_RECORD)
    assert record["outcome"] == "failed"
    assert START_NS <= int(record["start_time_ns"]) <= int(record["stop_time_ns"]) <= traffic.t_ns


def test_a_crash_keeps_the_last_flushed_counts_and_star_recover_accounts_for_them(tmp_path):
    recorder = make_recorder(tmp_path, flush_period_s=0.05)
    episode = recorder.start(EpisodeInfo(task="t"), START_NS)
    traffic = Traffic()
    traffic.offer(recorder, 40, pause_s=0.005)
    time.sleep(0.2)                                  # flushed, with a counters record
    traffic.offer(recorder, 40)
    crashed = tmp_path / "crashed" / episode.path.name
    crashed.parent.mkdir()
    shutil.copyfile(episode.path, crashed)           # the file as a kill -9 would leave it now
    recorder.stop(traffic.t_ns)
    flushed = parse_stats_record(last_record(metadata_records(scan(crashed)), STATS_RECORD))
    assert all(c.received >= 40 for c in flushed.values())       # counts as of a flush
    recover_file(crashed)
    in_file, metadata = file_contents(crashed)
    recovered = parse_stats_record(last_record(metadata, STATS_RECORD))
    assert set(recovered) == {TOPICS[k].name for k in KEYS}
    assert_accounted(recovered, in_file)
    for topic, c in recovered.items():       # never fewer than the recorder had counted
        assert not c.complete and c.received >= flushed[topic].received


def test_recovered_counters_without_any_record_are_marked_incomplete():
    c = recovered_counters(None, 7)
    assert (c.received, c.written, c.lost_in_crash, c.complete) == (7, 7, 0, False)
    c = recovered_counters(TopicCounters(received=20, written=12, dropped_queue_full=3), 15)
    assert (c.received, c.written, c.dropped_queue_full, c.lost_in_crash) == (20, 15, 3, 2)
    assert c.unaccounted() == 0
