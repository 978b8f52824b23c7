"""The recorder node over real Fast DDS: an episode is written the way rosbag2's MCAP storage
writes bags, read back by mcap + mcap-ros2-support AND by rosbags, and matches what was sent."""
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String

from recorder_helpers import TrafficPublisher, call_trigger, recorder_parameters
from star_msgs_py.contract import TOPICS, message_class
from star_msgs_py.qos import qos_for
from star_msgs_py.stamps import stamp_to_ns
from star_teleop.record_node import RecorderNode
from star_teleop.recording.episode_metadata import (EPISODE_RECORD, STATS_RECORD, TOPICS_RECORD,
                                                    last_record, parse_stats_record)
from star_teleop.recording.message_definitions import message_definition
from star_teleop.recording.settings import RecorderSettings

RECORDED = RecorderSettings.from_file().topics
INSTRUCTION = "put the earbud in its case"


def read_mcap(path):
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages = [(channel.topic, message, decoded) for _, channel, message, decoded
                    in reader.iter_decoded_messages(log_time_order=True)]
    return header, summary, metadata, messages


def record_episode(ros, tmp_path):
    """Record ~0.6 s of every configured topic (small images), return the file and the traffic."""
    node = ros.add(RecorderNode(context=ros.context,
                                parameter_overrides=recorder_parameters(tmp_path)))
    instruction = ros.publisher(TOPICS["instruction"].name, String, qos_for(TOPICS["instruction"]))
    instruction.publish(String(data=INSTRUCTION))  # latched: before the episode starts
    traffic = TrafficPublisher(ros, [k for k in RECORDED if k != "instruction"])
    traffic.wait_for_recorder()
    ros.wait_until(lambda: node._instruction == INSTRUCTION, 20.0, "latched instruction")
    start = call_trigger(ros, "recorder/start")
    assert start.success, start.message
    traffic.publish(rounds=30)
    reliable = [k for k in traffic.sent if TOPICS[k].qos == "command"]
    ros.wait_until(lambda: all(
        node.recorder.progress()[TOPICS[k].name].received == len(traffic.sent[k])
        for k in reliable), 20.0, "the recorder to receive every reliable command")
    time.sleep(0.3)
    stop = call_trigger(ros, "recorder/stop")
    assert stop.success, stop.message
    return Path(start.message), traffic


def test_recorded_episode_is_rosbag2_mcap_and_reads_back_with_two_independent_readers(ros, tmp_path):
    path, traffic = record_episode(ros, tmp_path)
    check_rosbag2_fields(path, ros)
    check_messages_match_what_was_published(path, traffic)
    check_rosbags_reads_the_directory(path)


def check_rosbag2_fields(path, ros):
    assert path.name == f"{path.parent.name}_0.mcap"          # what `ros2 bag reindex` finds
    assert (path.parent / "metadata.yaml").is_file()
    header, summary, metadata, messages = read_mcap(path)
    assert header.profile == "ros2"
    by_topic = {c.topic: c for c in summary.channels.values()}
    for key in RECORDED:
        spec = TOPICS[key]
        channel = by_topic[spec.name]
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding) == (spec.msg_type, "ros2msg")
        assert schema.data.decode() == message_definition(spec.msg_type).text
        assert channel.message_encoding == "cdr"
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        graph = ros.probe.get_publishers_info_by_topic(spec.name)
        assert channel.metadata["topic_type_hash"] == str(graph[0].topic_type_hash)
        offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert [(p["reliability"], p["durability"]) for p in offered] == [
            (g.qos_profile.reliability.short_key, g.qos_profile.durability.short_key)
            for g in graph]
        assert set(offered[0]) == {"history", "depth", "reliability", "durability", "deadline",
                                   "lifespan", "liveliness", "liveliness_lease_duration",
                                   "avoid_ros_namespace_conventions"}
    assert summary.statistics.message_count == len(messages)
    rosbag2 = yaml.safe_load(last_record(metadata, "rosbag2")["serialized_metadata"])
    assert rosbag2["version"] == 9 and rosbag2["storage_identifier"] == "mcap"
    assert rosbag2["relative_file_paths"] == [path.name] and rosbag2["ros_distro"] == "jazzy"
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in rosbag2["topics_with_message_count"]}
    assert counts == {summary.channels[c].topic: n
                      for c, n in summary.statistics.channel_message_counts.items()}
    episode = last_record(metadata, EPISODE_RECORD)
    assert (episode["task"], episode["operator"], episode["instruction"], episode["outcome"]) == \
        ("flip", "tester", INSTRUCTION, "success")
    stats = parse_stats_record(last_record(metadata, STATS_RECORD))
    assert all(c.dropped == 0 and c.written == c.received == counts.get(t, 0)
               for t, c in stats.items()), stats
    assert last_record(metadata, TOPICS_RECORD) == {k: TOPICS[k].name for k in RECORDED}


def check_messages_match_what_was_published(path, traffic):
    _, _, _, messages = read_mcap(path)
    name_to_key = {TOPICS[k].name: k for k in RECORDED}
    recorded = {k: [] for k in RECORDED}
    for topic, message, decoded in messages:
        key = name_to_key[topic]
        native = deserialize_message(message.data, message_class(TOPICS[key].msg_type))
        recorded[key].append(native)
        if hasattr(native, "header"):
            assert message.publish_time == stamp_to_ns(native.header.stamp)   # source stamp
            assert stamp_to_ns(decoded.header.stamp) == message.publish_time   # mcap-ros2 agrees
            assert 0 <= message.log_time - message.publish_time < 10e9         # receive time
    assert [m.data for m in recorded["instruction"]] == [INSTRUCTION]
    for key, sent in traffic.sent.items():
        assert recorded[key], f"nothing recorded on {key}"
        assert all(m in sent for m in recorded[key]), f"{key}: a recorded message was never sent"
        if TOPICS[key].qos == "command":
            assert recorded[key] == sent, f"{key}: reliable commands must all arrive, in order"
    image = next(d for t, m, d in messages if t == TOPICS["head_camera/image"].name)
    assert bytes(image.data)[:4] and image.width == traffic.robot.image_shapes["head_camera"][1]


def check_rosbags_reads_the_directory(path):
    _, summary, _, _ = read_mcap(path)
    with AnyReader([path.parent]) as reader:
        assert {c.topic for c in reader.connections} == {TOPICS[k].name for k in RECORDED}
        count = 0
        for connection, timestamp, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == "sensor_msgs/msg/PointCloud2":
                forces = np.frombuffer(bytes(decoded.data), np.float32).reshape(-1, 4)[:, 3]
                assert forces.shape == (268,) and np.isfinite(forces).all()
            count += 1
        assert count == summary.statistics.message_count
        assert {c.digest for c in reader.connections} == \
            {message_definition(TOPICS[k].msg_type).type_hash for k in RECORDED}


def test_the_file_names_the_topic_each_stream_was_recorded_under(ros, tmp_path):
    ros.add(RecorderNode(context=ros.context, parameter_overrides=recorder_parameters(
        tmp_path, **{"topics.head_camera.image": "/robot/head/image_raw"})))
    start = call_trigger(ros, "recorder/start")
    assert start.success, start.message
    assert call_trigger(ros, "recorder/stop").success
    topics = last_record(read_mcap(Path(start.message))[2], TOPICS_RECORD)
    assert topics["head_camera/image"] == "/robot/head/image_raw"      # so star-export finds it
    assert topics["joint_states"] == TOPICS["joint_states"].name


def test_services_refuse_clearly_and_discard_deletes_the_episode(ros, tmp_path):
    node = ros.add(RecorderNode(context=ros.context,
                                parameter_overrides=recorder_parameters(tmp_path)))
    stop = call_trigger(ros, "recorder/stop")
    assert not stop.success and "no episode is being recorded" in stop.message
    first = call_trigger(ros, "recorder/start")
    assert first.success, first.message
    again = call_trigger(ros, "recorder/start")
    assert not again.success and "still being recorded" in again.message
    discard = call_trigger(ros, "recorder/discard")
    assert discard.success and "discarded" in discard.message
    assert not list(tmp_path.iterdir())
    assert call_trigger(ros, "recorder/start").success and node.recorder.recording


def test_malformed_bytes_are_recorded_verbatim_and_the_node_keeps_recording(ros, tmp_path):
    node = ros.add(RecorderNode(context=ros.context,
                                parameter_overrides=recorder_parameters(tmp_path)))
    traffic = TrafficPublisher(ros, ["left_arm/ee_command"])
    traffic.wait_for_recorder()
    assert call_trigger(ros, "recorder/start").success
    garbage = b"\x00\x01\x00\x00" + b"\xff" * 3   # CDR header, then a torn PoseStamped
    traffic.publishers["left_arm/ee_command"].publish(garbage)
    bad_instruction = ros.publisher(TOPICS["instruction"].name, String,
                                    qos_for(TOPICS["instruction"]))
    ros.wait_for_subscribers(bad_instruction)
    bad_instruction.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # absurd string length
    traffic.publish(rounds=5)
    ros.wait_until(lambda: node.recorder.progress()["/left_arm/ee_command"].received == 6, 20.0,
                   "garbage + 5 commands")
    stop = call_trigger(ros, "recorder/stop")
    assert stop.success, stop.message
    path = next(tmp_path.glob("*/*_0.mcap"))
    with open(path, "rb") as handle:
        data = [m.data for _, c, m in make_reader(handle).iter_messages()
                if c.topic == "/left_arm/ee_command"]
    assert data[0] == garbage
    assert [deserialize_message(d, PoseStamped) for d in data[1:]] == \
        traffic.sent["left_arm/ee_command"]


@pytest.mark.parametrize("stream_executor", ["taker", "node"])
def test_both_stream_executors_record_every_command_with_its_dds_sequence(ros, tmp_path,
                                                                         stream_executor):
    """The default lean taker (star_msgs_py.taker) and the node's own executor both take every
    reliable command, with the message info: DDS reception time and publication sequence."""
    node = ros.add(RecorderNode(context=ros.context, parameter_overrides=recorder_parameters(
        tmp_path, stream_executor=stream_executor)))
    assert (node._taker is not None) == (stream_executor == "taker")
    traffic = TrafficPublisher(ros, ["left_arm/ee_command", "joint_states"])
    traffic.wait_for_recorder()
    start = call_trigger(ros, "recorder/start")
    assert start.success, start.message
    traffic.publish(rounds=25, period_s=0.01)
    name = TOPICS["left_arm/ee_command"].name
    ros.wait_until(lambda: node.recorder.progress()[name].received == 25, 20.0, "25 commands")
    assert call_trigger(ros, "recorder/stop").success
    _, _, _, messages = read_mcap(start.message)
    commands = [m for topic, m, _ in messages if topic == name]
    assert len(commands) == 25
    sequences = [m.sequence for m in commands]
    assert sequences == list(range(sequences[0], sequences[0] + 25)) and sequences[0] >= 1
    sent = [stamp_to_ns(m.header.stamp) for m in traffic.sent["left_arm/ee_command"]]
    assert [m.publish_time for m in commands] == sent
    assert all(0 < m.log_time - m.publish_time < 10e9 for m in commands)   # DDS reception time
