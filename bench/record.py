"""Benchmark: the recorder under the contract's full sensor load through real Fast DDS.

A publisher (this process) sends every recorded contract stream at its contract rate, with the
three cameras at native resolution (1280x800 + 2 x 640x528 rgb8, 30 Hz: ~150 MB/s); the real
``star_teleop record`` runs as its own process and records one episode. Reported: published vs
delivered vs written per topic, the recorder's CPU, MB/s, the machine's load, and, in the same
run on the same messages, the recorder's write path (queue + writer thread + rosbag2 records,
fsync at close) against the raw ``mcap`` writer (same chunk size, fsync at close).

    source scripts/env.sh && python bench/record.py --duration 60
    python bench/record.py --duration 45 --busy 2       # a busy robot: two busy-loop processes
    python bench/record.py --stream-executor node       # rclpy's executor takes the streams
    python bench/record.py --buffered                   # writes through the page cache

``--busy N`` runs N busy-loop processes on the machine's cores for the whole episode (a robot
whose other work takes the CPU); the recorder must then still lose nothing it was delivered.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402

from star_msgs_py.paths import config_path  # noqa: E402
from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery  # noqa: E402

MB = 1e6


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (and its reaped children), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(v) for v in fields[11:15]) / os.sysconf("SC_CLK_TCK")


def machine_busy() -> tuple[float, float]:
    """(busy, total) jiffies of all CPUs, for the machine's utilisation over an interval."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


def read_sample(path: Path, max_bytes: float):
    """The first ``max_bytes`` of messages of a recorded file: (topic, log, publish, data)."""
    from mcap.reader import make_reader

    sample, size = [], 0
    with open(path, "rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages(log_time_order=False):
            sample.append((channel.topic, message.log_time, message.publish_time, message.data))
            size += len(message.data)
            if size >= max_bytes:
                break
    return sample, size


def raw_writer_seconds(sample, out: Path, topics) -> float:
    """Bare mcap Writer on the same messages, configured like the recorder (chunk size, no
    compression, chunk CRCs as in config/recorder.yaml), fsync at close."""
    from mcap.writer import CompressionType, Writer

    from star_teleop.recording.settings import RecorderSettings

    settings = RecorderSettings.from_file()
    start = time.perf_counter()
    with open(out, "wb") as handle:
        writer = Writer(handle, chunk_size=int(settings.chunk_size_mb * (1 << 20)),
                        compression=CompressionType.NONE, enable_crcs=settings.chunk_crc)
        writer.start(profile="ros2", library="bench")
        ids = {}
        for topic in topics:
            schema = writer.register_schema(topic.definition.type_name, "ros2msg",
                                            topic.definition.schema_data)
            ids[topic.name] = writer.register_channel(topic.name, "cdr", schema)
        for topic, log_ns, publish_ns, data in sample:
            writer.add_message(ids[topic], log_time=log_ns, data=data, publish_time=publish_ns)
        writer.finish()
        handle.flush()
        os.fsync(handle.fileno())
    return time.perf_counter() - start


def recorder_core_seconds(sample, out: Path, topics) -> float:
    """The recorder's write path (offer -> bounded queue -> writer thread -> close + fsync)."""
    from star_teleop.recording.episode_metadata import EpisodeInfo
    from star_teleop.recording.recorder import EpisodeRecorder
    from star_teleop.recording.settings import RecorderSettings

    settings = RecorderSettings.from_file().with_overrides(
        output_dir=str(out), min_free_space_mb=0.0, compression="none", queue_max_mb=4096.0)
    index = {t.name: i for i, t in enumerate(topics)}
    recorder = EpisodeRecorder(topics, settings)
    start = time.perf_counter()
    recorder.start(EpisodeInfo(task="bench"), time.time_ns())
    for topic, log_ns, _, data in sample:
        if not recorder.offer(index[topic], data, log_ns):
            raise RuntimeError("the recorder dropped a message in the throughput run")
    result = recorder.stop(time.time_ns())
    elapsed = time.perf_counter() - start
    shutil.rmtree(result.path.parent)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="episode length (s)")
    parser.add_argument("--sample-mb", type=float, default=600.0,
                        help="recorded data replayed through both writers for the ratio")
    parser.add_argument("--keep", action="store_true", help="keep the recorded episode")
    parser.add_argument("--dds-profile", default=str(config_path("fastdds_large_data.xml")),
                        help="Fast DDS XML profile for both processes ('' = Fast DDS defaults)")
    parser.add_argument("--busy", type=int, default=0,
                        help="busy-loop processes running during the episode")
    parser.add_argument("--stream-executor", default="taker", choices=("taker", "node"),
                        help="the recorder's stream_executor parameter")
    parser.add_argument("--buffered", action="store_true",
                        help="the recorder writes through the page cache (direct_io:=false)")
    parser.add_argument("--no-throughput", action="store_true",
                        help="skip the write-path comparison against the raw mcap writer")
    args = parser.parse_args()
    if args.dds_profile:
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = args.dds_profile
    else:
        os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    force_localhost_discovery()
    claim_domain_id()
    import rclpy
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from star_msgs_py.contract import SERVICES, TOPICS
    from star_msgs_py.runtime import SpinThread, call_service
    from star_teleop.recording.episode_metadata import STATS_RECORD, last_record, parse_stats_record
    from star_teleop.recording.episode_writer import RecordedTopic
    from star_teleop.recording.message_definitions import message_definition
    from star_teleop.recording.settings import RecorderSettings
    from star_teleop.recording.synthetic_traffic import ContractTrafficPublisher, SyntheticRobot

    keys = RecorderSettings.from_file().topics
    work = Path(tempfile.mkdtemp(prefix="star-bench-record-", dir=os.environ.get("STAR_BENCH_DIR")))
    recorder = subprocess.Popen(
        [sys.executable, "-m", "star_teleop.record_node", "--ros-args", "-p",
         f"output_dir:={work}", "-p", "min_free_space_mb:=0.0", "-p", "task:=bench",
         "-p", f"stream_executor:={args.stream_executor}",
         "-p", f"direct_io:={'false' if args.buffered else 'true'}"],
        stdout=subprocess.DEVNULL, stderr=open(work / "recorder.log", "w"),
        env=dict(os.environ, ROS_LOG_DIR=str(work)))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("bench_record_publisher", context=context)
    spin = SpinThread([node], context=context).start()
    try:
        publisher = ContractTrafficPublisher(node, keys, SyntheticRobot(seed=0, image_scale=1.0))
        publisher.wait_for_subscribers(60.0)
        started = call_service(node, Trigger, SERVICES["recorder/start"].name, timeout_s=300.0)
        if not started.success:
            raise RuntimeError(started.message)
        busy_loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                      for _ in range(args.busy)]
        load_before = os.getloadavg()
        cpu0, busy0, wall0 = cpu_seconds(recorder.pid), machine_busy(), time.monotonic()
        try:
            publisher.run(args.duration)
        finally:
            for loop in busy_loops:
                loop.kill()
                loop.wait()
        stopped = call_service(node, Trigger, SERVICES["recorder/stop"].name, timeout_s=300.0)
        cpu1, busy1, wall1 = cpu_seconds(recorder.pid), machine_busy(), time.monotonic()
        load_after = os.getloadavg()
        if not stopped.success:
            raise RuntimeError(stopped.message)
    finally:
        spin.stop()
        node.destroy_node()
        context.try_shutdown()
        recorder.terminate()
        recorder.wait(timeout=60)

    from mcap.reader import make_reader

    path = Path(started.message)
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        stats = parse_stats_record(last_record(
            ((m.name, m.metadata) for m in reader.iter_metadata()), STATS_RECORD))
    written = {summary.channels[c].topic: n for c, n in
               summary.statistics.channel_message_counts.items()}
    rows = []
    for key in keys:
        name = TOPICS[key].name
        c = stats[name]
        rows.append([name, TOPICS[key].rate_hz or "once", publisher.sent[key], c.received,
                     written.get(name, 0), c.dropped_queue_full + c.dropped_write_error,
                     c.dds_gaps])
    wall = wall1 - wall0
    file_mb = path.stat().st_size / MB
    profile = Path(args.dds_profile).name if args.dds_profile else "Fast DDS default transports"
    print_table(f"recorder under full contract load, {args.duration:.0f} s, Fast DDS localhost "
                f"({profile}), stream_executor {args.stream_executor}, "
                f"{'buffered' if args.buffered else 'O_DIRECT'} writes, {args.busy} busy loops",
                ["topic", "Hz", "published", "delivered", "written", "dropped in recorder",
                 "DDS gaps"], rows)

    busy = (busy1[0] - busy0[0]) / max(1, busy1[1] - busy0[1])
    throughput = []
    if not args.no_throughput:
        topics = [RecordedTopic(TOPICS[k].name, message_definition(TOPICS[k].msg_type)) for k in keys]
        sample, sample_bytes = read_sample(path, args.sample_mb * MB)
        raw, core = [], []
        for _ in range(2):  # alternate, so a burst of load elsewhere hits both
            raw.append(raw_writer_seconds(sample, work / "raw.mcap", topics))
            (work / "raw.mcap").unlink()
            core.append(recorder_core_seconds(sample, work / "core", topics))
        raw_mbps, core_mbps = sample_bytes / MB / min(raw), sample_bytes / MB / min(core)
        throughput = [
            [f"raw mcap writer on {sample_bytes / MB:.0f} MB of these messages (MB/s)", raw_mbps],
            ["recorder write path on the same messages (MB/s)", core_mbps],
            ["recorder / raw mcap writer", core_mbps / raw_mbps]]
    print_table("recorder throughput and load", ["metric", "value"], [
        ["episode wall time (s)", wall],
        ["camera payload published (MB/s)", publisher.camera_bytes / MB / wall],
        ["file written (MB/s)", file_mb / wall],
        ["messages published / delivered / written",
         f"{sum(publisher.sent.values())} / {sum(c.received for c in stats.values())} / "
         f"{sum(written.values())}"],
        ["lost inside the recorder (of delivered)",
         sum(c.dropped_queue_full + c.dropped_write_error for c in stats.values())],
        ["recorder process CPU (% of one core)", 100 * (cpu1 - cpu0) / wall],
        ["machine CPU busy during run (% of all cores)", 100 * busy],
        ["load average 1 min before / after", f"{load_before[0]:.2f} / {load_after[0]:.2f}"],
        *throughput,
    ])
    if args.keep:
        print(f"kept {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
