"""star-ops drives the stack without ros2cli: episodes, the policy, teleoperation, sim resets
(real nodes here, star-ops in its own process as a user runs it), the topic health check and
the bag summary."""
from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time
from pathlib import Path

from rclpy.parameter import Parameter

from policy_fixtures import tiny_checkpoint
from recorder_helpers import TrafficPublisher, recorder_parameters
from synthetic_episodes import full_episode_stamps, write_episode
from star_sim_bridge.sim_node import SimNode
from star_teleop.glove_node import GloveTeleopNode
from star_teleop.ops.bag_info import bag_summary
from star_teleop.ops.health import Observed, assess
from star_teleop.ops.shm import shm_usage
from star_teleop.record_node import RecorderNode
from star_teleop.recording.synthetic_traffic import SyntheticRobot

OPS = str(Path(sys.executable).parent / "star-ops")


def ops(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([OPS, *args], capture_output=True, text=True, timeout=timeout)


def test_health_rows_say_what_is_wrong():
    now = 1_000 * 10**9
    wall = 1_800_000_000 * 10**9
    rows = assess({
        "a": ("/a", 30.0, Observed(publishers=0)),
        "b": ("/b", 30.0, Observed(publishers=1)),
        "c": ("/c", 30.0, Observed(1, 30, now - 10**7)),          # 10 / s in a 3 s window
        "d": ("/d", 30.0, Observed(1, 90, now - 5 * 10**9)),
        "e": ("/e", 30.0, Observed(1, 90, wall)),
        "f": ("/f", 30.0, Observed(1, 90, now - 10**7)),
        "g": ("/g", None, Observed(1, 1, None)),
    }, 3.0, now, True)
    assert [r.status for r in rows] == ["missing", "silent", "slow", "stale", "clock", "ok", "ok"]
    assert rows[4].clock == "wall time" and rows[5].clock == "sim time"
    assert rows[5].rate_hz == 30.0 and abs(rows[5].age_s - 0.01) < 1e-9


def test_bag_summary_reads_like_ros2_bag_info(tmp_path):
    path = write_episode(tmp_path, SyntheticRobot(seed=0, image_scale=0.1),
                         full_episode_stamps(1.0), name="ep")
    text = bag_summary(path.parent)
    assert "Storage id:        mcap" in text and "Duration:" in text
    assert "Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: " in text
    assert "Episode:           task 'flip', outcome 'success'" in text


def test_episode_commands_drive_the_recorder(ros, tmp_path):
    node = ros.add(RecorderNode(context=ros.context,
                                parameter_overrides=recorder_parameters(tmp_path)))
    traffic = TrafficPublisher(ros, ["joint_states"])
    traffic.wait_for_recorder()
    start = ops("episode", "start")
    assert start.returncode == 0, start.stderr
    assert "/recorder/start_episode: ok" in start.stdout and node.recorder.recording is not None
    traffic.publish(rounds=5)
    stop = ops("episode", "stop")
    assert stop.returncode == 0 and "ok" in stop.stdout, stop.stdout + stop.stderr
    again = ops("episode", "stop")
    assert again.returncode == 1 and "refused" in again.stdout
    summary = ops("bag", str(tmp_path))
    assert summary.returncode == 0 and "Topic: /joint_states" in summary.stdout, summary.stderr


def test_a_missing_service_is_one_line_and_status_1():
    result = ops("--timeout", "1", "episode", "discard")
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        "star-ops: service /recorder/discard_episode is not available within 1.0 s"]


def test_policy_and_teleop_switches(ros, tmp_path):
    from star_policy.infer_node import PolicyNode

    policy = ros.add(PolicyNode(context=ros.context, parameter_overrides=[
        Parameter("checkpoint", value=str(tiny_checkpoint(tmp_path / "ckpt")))]))
    glove = ros.add(GloveTeleopNode(context=ros.context))
    assert ops("policy", "disable").returncode == 0
    assert policy.get_parameter("enabled").value is False
    assert ops("policy", "enable").returncode == 0
    assert policy.get_parameter("enabled").value is True
    assert ops("teleop", "engage").returncode == 0 and glove.engaged
    assert ops("teleop", "disengage").returncode == 0 and not glove.engaged


def test_sim_reset_and_health(ros):
    sim = ros.add(SimNode(context=ros.context, parameter_overrides=[
        Parameter("render_width", value=64), Parameter("render_height", value=64)]))
    reset = ops("sim", "reset", "--task", "postcard_retrieval", "--seed", "3")
    assert reset.returncode == 0, reset.stdout + reset.stderr
    assert sim.runner.sim.task.name == "postcard_retrieval"
    assert sim.get_parameter("seed").value == 3
    ros.wait_until(lambda: sim.published["joint_states"] > 10, 60.0, "the sim publishing")
    health = ops("health", "--seconds", "2")
    assert health.returncode == 1, health.stdout      # nobody commands the arms here
    *row_lines, summary, shared_memory = health.stdout.splitlines()
    rows = {line.split()[1]: line for line in row_lines}
    # present and on sim time; its rate is "slow" when a loaded machine runs the sim below
    # real time (the rate is what the machine gives, not behaviour to assert)
    assert rows["/joint_states"].split()[0] in ("ok", "slow") and "sim time" in rows["/joint_states"]
    assert rows["/left_arm/ee_command"].startswith("missing")
    assert rows["/star/instruction"].split()[0] == "ok" and " - s" in rows["/star/instruction"]
    assert "topics ok (listener on sim time)" in summary
    assert shared_memory.startswith("shared memory:") and "Fast DDS segments" in shared_memory


def test_shm_usage_tells_held_segments_from_dead_ones(tmp_path):
    for name in ("fastrtps_0123456789abcdef", "fastrtps_fedcba9876543210"):
        (tmp_path / name).write_bytes(b"x" * 65536)
        (tmp_path / f"{name}_el").touch()
    (tmp_path / "fastrtps_port7000").write_bytes(b"x" * 4096)    # a port, not a segment
    held = os.open(tmp_path / "fastrtps_0123456789abcdef_el", os.O_RDONLY)
    fcntl.flock(held, fcntl.LOCK_EX)           # as a live Fast DDS participant holds it
    try:
        usage = shm_usage(tmp_path)
    finally:
        os.close(held)
    dead_bytes = (tmp_path / "fastrtps_fedcba9876543210").stat().st_blocks * 512
    assert (usage.segments, usage.zombie_segments, usage.zombie_bytes) == (2, 1, dead_bytes)
    assert "1 of them left by dead processes" in usage.line() and "fastdds shm clean" in usage.line()
    assert shm_usage(tmp_path / "absent").size_bytes == 0                      # no error
    assert shm_usage(tmp_path).zombie_segments == 2                             # lock let go


def test_a_node_killed_hard_leaves_segments_that_shm_usage_calls_dead():
    """A real rclpy node's Fast DDS segments are live while it runs and zombies after kill -9;
    ``fastdds shm clean`` (which the line names) then frees them."""
    before = shm_usage()
    node = subprocess.Popen([sys.executable, "-c", (
        "import rclpy, time\nfrom std_msgs.msg import String\nrclpy.init()\n"
        "node = rclpy.create_node('shm_probe')\nnode.create_publisher(String, 'shm_probe', 10)\n"
        "print('up', flush=True)\ntime.sleep(120)\n")], stdout=subprocess.PIPE, text=True)
    try:
        assert node.stdout.readline().strip() == "up"
        live = shm_usage()
    finally:
        node.kill()
        node.wait()
    dead = shm_usage()
    assert live.segments > before.segments and live.zombie_segments == before.zombie_segments
    assert dead.zombie_segments >= before.zombie_segments + 1
    assert dead.zombie_bytes > before.zombie_bytes and "fastdds shm clean" in dead.line()
    clean = subprocess.run([str(Path(sys.executable).parent / "fastdds"), "shm", "clean"],
                           capture_output=True, text=True, timeout=60)
    assert clean.returncode == 0, clean.stdout + clean.stderr
    assert shm_usage().zombie_segments == 0, shm_usage()
