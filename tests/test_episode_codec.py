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


def test_completion_times_give_the_status_as_of_a_sim_time():
    status = EpisodeStatus("stacked_book_retrieval", 2, ("pull", "grasp", "retrieve", "place"),
                           (True, True, True, False), False, episode_start_ns=100,
                           stamp_ns=9_000, completed_ns=(1_000, 2_000, 5_000, -1))
    back = decode_episode_status(encode_episode_status(status))
    assert back == status
    assert back.as_of(4_999).sequence == "1100" and back.as_of(4_999).completed_ns[2] == -1
    assert back.as_of(5_000).sequence == "1110" and not back.as_of(10**9).success
    done = EpisodeStatus("t", 1, ("a",), (True,), True, completed_ns=(7,))
    assert done.as_of(7).success and not done.as_of(6).success
    plain = EpisodeStatus("t", 1, ("a",), (True,), True)          # no times: unchanged
    assert plain.as_of(0) == plain
