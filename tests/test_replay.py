"""Exactness of the data path, offline: a recorded sim episode exported, looked up by the
observation's time since its episode start, made relative to the observation's state,
normalized and unnormalized, made absolute and executed by the policy node's controller gives
back the recorded actions, each at its frame's time."""
import json

import h5py
import numpy as np
import pytest

from synthetic_episodes import START_NS, full_episode_stamps, write_episode
from star_msgs_py import rotations
from star_msgs_py.contract import ACTION_HORIZON, CAMERAS
from star_msgs_py.episode_codec import EpisodeStatus, encode_episode_status
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, as_targets
from star_policy.control.chunking import ActionChunker
from star_policy.control.controller import PolicyController
from star_policy.control.observations import ObservationCache, Snapshot, stream_keys
from star_policy.control.replay import ReplayError, ReplayPolicy
from star_policy.control.safety import SafetyLimits
from star_policy.evaluation.replay import replay_trials
from star_policy.training.data import dataset_norm_stats
from star_teleop.dataset import layout
from star_teleop.dataset.export import export_episode, write_dataset_index
from star_teleop.dataset.settings import ExportSettings
from star_teleop.recording.synthetic_traffic import NS, SyntheticRobot

TASK = "multi_object_grasping"
SEED = 3
EPISODE_START = START_NS - NS // 5          # the sim's episode began 0.2 s before the recording
PERIOD = NS / 30


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A 2 s synthetic sim recording of seed 3 with its episode status, exported."""
    root = tmp_path_factory.mktemp("replay")
    stamps = full_episode_stamps(2.0)
    statuses = {START_NS + k * NS // 10: encode_episode_status(EpisodeStatus(
        TASK, SEED, ("grasp", "dispose"), (k > 10, False), False, episode_start_ns=EPISODE_START,
        stamp_ns=START_NS + k * NS // 10)) for k in range(20)}
    stamps["episode/status"] = sorted(statuses)
    mcap = write_episode(root, SyntheticRobot(seed=1, image_scale=0.05), stamps,
                         replace={("episode/status", t): m for t, m in statuses.items()})
    settings = ExportSettings.from_file()
    result = export_episode(mcap, root / "dataset", settings, progress=False)
    write_dataset_index(root / "dataset", settings)
    with h5py.File(result.path) as h5:
        ticks, action, state = (h5[layout.TIMESTAMPS][:], h5[layout.ACTION][:],
                                h5[layout.STATE][:])
        camera = h5[layout.source_stamp_key("head_camera/image")][:]
    return root / "dataset", ticks, action, state, camera


def same_actions(got, want, atol=2e-5):
    """Absolute actions equal to float tolerance (quaternions up to sign)."""
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    for ee in EE_SLICES.values():
        np.testing.assert_allclose(got[..., ee.start:ee.start + 3], want[..., ee.start:ee.start + 3],
                                   atol=atol)
        q, q_want = got[..., ee.start + 3:ee.stop], want[..., ee.start + 3:ee.stop]
        sign = np.where(np.sum(q * q_want, axis=-1, keepdims=True) < 0, -1.0, 1.0)
        np.testing.assert_allclose(sign * q, q_want, atol=1e-6)
    for hand in HAND_SLICES.values():
        np.testing.assert_allclose(got[..., hand], want[..., hand], atol=atol)


def padded(action, k, horizon=ACTION_HORIZON):
    return action[np.minimum(k + np.arange(horizon), len(action) - 1)]


def other_state(state):
    """A state the replayed robot might be in: not the recorded one."""
    s = state.copy()
    s[0:3] += [0.03, -0.02, 0.01]
    s[3:7] = rotations.multiply(s[3:7], [0.0, np.sin(0.1), 0.0, np.cos(0.1)])
    s[14:24] += 0.2
    return s


def test_an_observation_finds_exactly_the_frame_built_from_it(dataset):
    """Frame k holds the camera image stamped camera[k]: an observation with that image is
    looked up by its time since episode start and finds frame k, whatever its other streams."""
    path, ticks, _, _, camera = dataset
    episode = ReplayPolicy(path).episodes[(TASK, SEED)]
    assert episode.origin.episode_start_ns == EPISODE_START
    assert np.all(np.diff(camera) > 0)                     # one new image per frame
    for k in range(len(ticks)):
        assert episode.frame_of(int(camera[k] - EPISODE_START)) == k
        assert episode.frame_of(int(ticks[k] - EPISODE_START)) == k
        if k:
            assert episode.frame_of(int(ticks[k - 1] - EPISODE_START) + 1) == k
    assert episode.frame_of(0) == 0                        # before the recording: its first frame
    assert episode.frame_of(int(ticks[-1] - EPISODE_START) + 10 * NS) == len(ticks) - 1
    assert episode.end_s == pytest.approx((ticks[-1] - EPISODE_START) / 1e9)


def test_replayed_chunks_give_back_the_recorded_actions(dataset):
    """export -> normalize -> unnormalize -> targets, whatever state the robot shows."""
    path, ticks, action, state, camera = dataset
    replay = ReplayPolicy(path)
    later = 40 * NS                                        # the replay's episode starts later
    replay.start_episode(TASK, SEED, EPISODE_START + later)
    stats = dataset_norm_stats(path)
    for k in (0, 1, 17, len(ticks) - 30, len(ticks) - 1):
        chunk = replay.chunk(int(camera[k]) + later)
        assert chunk.shape == (ACTION_HORIZON, 64) and not chunk[:, 34:].any()
        same_actions(as_targets(chunk), padded(action, k))
        # the chunk is the normalized training target, unnormalized
        target = stats.action.normalize(padded(action, k), stats.mode)
        np.testing.assert_allclose(chunk, stats.action.unnormalize(target, stats.mode), atol=1e-6)
    assert replay.served[(TASK, SEED)] == 5


def test_the_controller_executes_the_replayed_chunk_at_the_recorded_times(dataset):
    """Chunk anchoring and latency skipping: a chunk starts at its observation's time (its camera
    frame), not when the snapshot was taken (25 ms later); answered 4 periods after the image,
    frame k + 4's action goes out at once, then one recorded frame per tick."""
    path, _, action, state, camera = dataset
    replay = ReplayPolicy(path)
    replay.start_episode(TASK, SEED, EPISODE_START)
    keys = stream_keys(tuple(CAMERAS), True)
    cache = ObservationCache(tuple(CAMERAS), True, 32, {k: 10.0 for k in keys if k != "instruction"})
    free = SafetyLimits(max_ee_step_m=10.0, max_ee_step_rad=10.0, max_joint_step_rad=10.0,
                        max_chunk_offset_m=10.0, max_chunk_joint_offset_rad=10.0)
    controller = PolicyController(cache, ActionChunker(30.0, ACTION_HORIZON, 10), free)
    k = 12
    image, observed = int(camera[k]), other_state(state[k])
    for key in keys:                                       # the robot as the node would see it
        cache.put(key, image + (3_000_000 if key == "joint_states" else 0), {
            "joint_states": {"left": observed[14:24], "right": observed[24:34]},
            "left_arm/ee_pose": observed[0:7], "right_arm/ee_pose": observed[7:14],
            "instruction": "pick"}.get(key, np.zeros((8, 8, 3), np.uint8) if "image" in key
                                       else np.zeros(268, np.float32)))
    snapshot = controller.request(image + 25_000_000)
    assert isinstance(snapshot, Snapshot) and snapshot.observed_ns == image
    np.testing.assert_allclose(snapshot.state, observed, atol=1e-6)
    assert controller.deliver(replay.chunk(snapshot.observed_ns), snapshot,
                              image + 4 * int(PERIOD)) is None
    for step in range(4, 30):
        tick = controller.tick(image + round(step * PERIOD) + 1_000_000)   # the timer's phase
        assert tick.hold is None
        same_actions(tick.command, action[k + step])


def test_replay_refuses_clearly_without_an_episode_or_its_seed(dataset, tmp_path):
    path, ticks, _, state, _ = dataset
    replay = ReplayPolicy(path)
    with pytest.raises(ReplayError, match="no episode status"):
        replay.chunk(int(ticks[0]))
    replay.start_episode(TASK, SEED + 1, EPISODE_START)
    with pytest.raises(ReplayError, match=f"no episode of {TASK} seed {SEED + 1}"):
        replay.chunk(int(ticks[0]))
    (tmp_path / "episodes").mkdir()
    (tmp_path / "norm_stats.json").write_text((path / "norm_stats.json").read_text())
    with pytest.raises(ReplayError, match="no sim episodes"):
        ReplayPolicy(tmp_path)


def test_replay_trials_come_from_the_dataset_with_the_recorded_outcome(dataset):
    path, ticks, _, _, _ = dataset
    [trial] = replay_trials(path)
    assert (trial.task, trial.seed, trial.expected) == (TASK, SEED, "10")
    assert trial.seconds == pytest.approx((ticks[-1] - EPISODE_START) / 1e9)
    assert json.loads((path / "dataset.json").read_text())["episodes"][0]["seed"] == SEED
    with pytest.raises(ValueError, match="no sim episode of task earbud_flipping"):
        replay_trials(path, "earbud_flipping")
