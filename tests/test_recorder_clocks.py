"""Mixed clocks are caught when an episode starts, not at export: a recorder on wall time next
to streams stamped in sim time (star-sim's) refuses the start with the one-line fix
(use_sim_time:=true), and STAR_USE_SIM_TIME=1 puts every star-* node but star-sim on sim time."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from rcl_interfaces.srv import GetParameters
from rclpy.serialization import serialize_message

from recorder_helpers import TrafficPublisher, call_trigger, recorder_parameters
from star_msgs_py.contract import TOPICS
from star_msgs_py.pose_codec import encode_pose
from star_msgs_py.qos import qos_for
from star_msgs_py.runtime import call_service
from star_teleop.record_node import RecorderNode
from star_teleop.recording.clock_check import clock_mismatch, header_stamp_ns

SIM_STAMP_NS = 12_500_000_000                     # 12.5 s of sim time
POSE = np.array([0.3, 0.1, 0.9, 0.0, 0.0, 0.0, 1.0])


def test_the_header_stamp_is_read_from_the_serialized_message():
    data = serialize_message(encode_pose(POSE, stamp_ns=SIM_STAMP_NS, frame_id="base_link"))
    assert header_stamp_ns(data) == SIM_STAMP_NS
    assert header_stamp_ns(serialize_message(encode_pose(POSE, stamp_ns=0))) is None
    assert header_stamp_ns(b"\x00\x01") is None


def test_mismatch_names_the_streams_the_clocks_and_the_fix():
    wall = time.time_ns()
    line = clock_mismatch(wall, False, {"/sim/a": SIM_STAMP_NS, "/glove/left": wall - 10**8},
                          300.0)
    assert line.startswith("/sim/a stamped on sim time") and "wall time" in line
    assert "use_sim_time:=true" in line and "/glove/left" not in line and "\n" not in line
    line = clock_mismatch(SIM_STAMP_NS, True, {"/glove/left": wall}, 300.0)
    assert "/glove/left stamped on wall time" in line and "this recorder's sim time" in line
    assert clock_mismatch(SIM_STAMP_NS, True, {"/sim/a": SIM_STAMP_NS - 10**9}, 300.0) is None


def _publish_sim_stamped_pose(ros, node):
    key = "left_arm/ee_pose"
    pub = ros.publisher(TOPICS[key].name, TOPICS[key].msg_type, qos_for(TOPICS[key]))
    ros.wait_for_subscribers(pub)
    ros.publish_while(pub, encode_pose(POSE, stamp_ns=SIM_STAMP_NS, frame_id="base_link"),
                      lambda: node._newest[node.settings.topics.index(key)] is None)
    return TOPICS[key].name


def test_a_wall_time_recorder_refuses_sim_stamped_streams(ros, tmp_path):
    node = ros.add(RecorderNode(context=ros.context,
                                parameter_overrides=recorder_parameters(tmp_path / "a")))
    traffic = TrafficPublisher(ros, ["right_arm/ee_pose"])        # stamped now: wall time
    traffic.wait_for_recorder()
    traffic.publish(rounds=3)
    name = _publish_sim_stamped_pose(ros, node)
    start = call_trigger(ros, "recorder/start")
    assert not start.success
    assert start.message.startswith(f"refused: {name} stamped on sim time")
    assert "use_sim_time:=true" in start.message and "right_arm" not in start.message
    assert node.recorder.recording is None and not (tmp_path / "a").exists()


def test_the_check_can_be_switched_off(ros, tmp_path):
    node = ros.add(RecorderNode(context=ros.context, parameter_overrides=recorder_parameters(
        tmp_path / "b", max_clock_offset_s=0.0)))
    _publish_sim_stamped_pose(ros, node)
    start = call_trigger(ros, "recorder/start")
    assert start.success, start.message
    assert call_trigger(ros, "recorder/discard").success


def _use_sim_time_of(ros, node_name: str) -> bool:
    request = GetParameters.Request(names=["use_sim_time"])
    response = call_service(ros.probe, GetParameters, f"/{node_name}/get_parameters", request,
                            timeout_s=60.0)
    return response.values[0].bool_value


def test_one_switch_puts_the_nodes_on_sim_time(ros, tmp_path):
    env = {**os.environ, "STAR_USE_SIM_TIME": "1"}
    command = [str(Path(sys.executable).parent / "star-record"), "--ros-args",
               "-p", f"output_dir:={tmp_path}", "-r", "__node:=clock_switch_recorder"]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert _use_sim_time_of(ros, "clock_switch_recorder") is True
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    # an explicit use_sim_time:=false after the switch wins
    proc = subprocess.Popen(command[:-2] + ["-r", "__node:=clock_switch_recorder_2", "-p",
                                            "use_sim_time:=false"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert _use_sim_time_of(ros, "clock_switch_recorder_2") is False
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_export_of_a_mixed_clock_recording_names_the_cause(tmp_path):
    """An episode recorded before the check (joint states in sim time, the rest in wall time)
    fails to export with the clocks and the fix named, not only 'a stream 1.8e12 ms old'."""
    import pytest

    from synthetic_episodes import START_NS, full_episode_stamps, write_episode
    from star_teleop.dataset.export import ExportError, export_episode
    from star_teleop.dataset.settings import ExportSettings
    from star_teleop.recording.synthetic_traffic import SyntheticRobot

    stamps = full_episode_stamps(1.0)
    stamps["joint_states"] = [t - START_NS + 5 * 10**9 for t in stamps["joint_states"]]
    mcap = write_episode(tmp_path / "episodes", SyntheticRobot(seed=0, image_scale=0.1), stamps,
                         name="mixed")
    with pytest.raises(ExportError, match=r"stamped on different clocks \(sim time: "
                                          r"joint_states; wall time: .*use_sim_time:=true"):
        export_episode(mcap, tmp_path / "dataset", ExportSettings.from_file(), progress=False)
