"""Episode status codec: round trip, the paper's TCR and completion sequence, malformed input."""
import pytest
from diagnostic_msgs.msg import KeyValue

from star_msgs_py.episode_codec import EpisodeStatus, decode_episode_status, encode_episode_status
from star_msgs_py.errors import ContractError


def test_round_trip_and_paper_tcr_example():
    # Paper appendix: first object neither grasped nor disposed, all else done -> 01011111, 0.75.
    status = EpisodeStatus("multi_object_grasping", 3, tuple(f"s{i}" for i in range(8)),
                           (False, True, False, True, True, True, True, True), False,
                           episode_start_ns=10, stamp_ns=2_000_000_123)
    back = decode_episode_status(encode_episode_status(status))
    assert back == status
    assert back.sequence == "01011111" and back.task_completion_rate == 0.75


def test_malformed_status_raises():
    msg = encode_episode_status(EpisodeStatus("t", 1, ("a",), (True,), True))
    msg.status[0].values.append(KeyValue(key="subtask/b", value="yes"))
    with pytest.raises(ContractError):
        decode_episode_status(msg)
    msg.status = []
    with pytest.raises(ContractError):
        decode_episode_status(msg)
    with pytest.raises(ContractError):
        EpisodeStatus("t", 1, ("a", "b"), (True,), False)
