"""Real-time chunking as a chunk-execution mode: which steps of the executing chunk a new chunk
continues (ActionChunker.guide_for), the policy reproducing the frozen ones in its own action
space, the same over star-serve's wire, and the policy node running in the mode on real DDS."""
import numpy as np
import pytest

from policy_fixtures import tiny_checkpoint
from star_msgs_py.vectors import ACTIVE_MASK
from star_policy.control.chunking import ActionChunker
from star_policy.model.policy import ChunkGuide, VTLAPolicy
from star_policy.serving.client import RemotePolicy, ServerError
from star_policy.serving.served import ServedPolicy
from star_policy.serving.server import PolicyServer
from test_policy_node import Traffic, start_policy
from test_serve import raw_observation

PERIOD = 1e9 / 30


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return tiny_checkpoint(tmp_path_factory.mktemp("rtc") / "ckpt")


def test_guide_aligns_the_executing_chunk_and_counts_the_delay():
    chunker = ActionChunker(30.0, 50, 10)
    assert chunker.guide_for(0, 0) is None                  # nothing to continue
    chunk = np.arange(50, dtype=np.float32)[:, None] * np.ones((1, 64), np.float32)
    chunker.add(chunk, t0_ns=0)
    t0 = int(8 * PERIOD)                                    # the new chunk starts at old step 8
    rows, frozen, overlap = chunker.guide_for(t0, t0 + 3.5 * PERIOD)
    assert np.array_equal(rows[:42, 0], np.arange(8, 50)) and np.all(rows[42:, 0] == 49)
    assert frozen == 4 and overlap == 40                   # steps 0..3 play before it arrives
    assert chunker.guide_for(t0, t0)[1] == 0                # no delay: nothing frozen
    late = int(45 * PERIOD)                                 # only 5 old steps left to overlap
    assert chunker.guide_for(late, late + 9 * PERIOD)[1:] == (5, 5)


def test_policy_reproduces_frozen_steps_in_its_action_space(checkpoint):
    policy = VTLAPolicy.from_checkpoint(checkpoint)
    obs = raw_observation(ServedPolicy(policy))
    args = (obs.images, obs.tactile_images, obs.state, obs.instruction)
    previous = policy.infer(*args, seed=1)
    guided = policy.infer(*args, seed=2, rtc=ChunkGuide(previous, 5, 40))
    plain = policy.infer(*args, seed=2)
    assert np.array_equal(guided[:5], previous[:5])
    assert np.array_equal(policy.infer(*args, seed=2, rtc=ChunkGuide(previous, 0, 0)), plain)
    near = slice(5, 15)
    assert (np.abs(guided[near] - previous[near])[:, ACTIVE_MASK].mean()
            < np.abs(plain[near] - previous[near])[:, ACTIVE_MASK].mean())


def test_rtc_over_the_wire(checkpoint):
    served = ServedPolicy(VTLAPolicy.from_checkpoint(checkpoint))
    server = PolicyServer(served, "127.0.0.1", 0).start()
    remote = RemotePolicy(server.url)
    try:
        obs = raw_observation(served)
        previous = remote.infer(obs, seed=1)
        guided = remote.infer(obs, seed=2, rtc=ChunkGuide(previous, 7, 40))
        assert np.array_equal(guided[:7], previous[:7])
        with pytest.raises(ServerError, match="frozen_steps <= overlap_steps"):
            remote.infer(obs, rtc=ChunkGuide(previous, 41, 40))
        assert remote.connected                            # an error reply, not a lost link
    finally:
        remote.close()
        server.stop()


def test_policy_node_runs_in_rtc_mode(ros, checkpoint):
    traffic = Traffic(ros)
    try:
        policy = start_policy(ros, checkpoint, **{"rtc.enabled": True, "inference.seed": 0})
        traffic.start()
        ros.wait_until(lambda: policy.controller.counts["rtc_guided"] >= 2
                       and policy.controller.counts["chunks"] >= 3, timeout=120.0,
                       what="chunks continuing their predecessors")
    finally:
        traffic.stop()
    assert policy.controller.counts["refused_chunks"] == 0
    assert policy.controller.counts["commands"] > 0
    with pytest.raises(ValueError, match="rtc.enabled"):
        start_policy(ros, checkpoint, **{"rtc.enabled": True, "temporal_ensemble": True})
