"""Training samples from an exported dataset: chunk boundaries, padding masks, action targets,
future tactile targets, the model's preprocessing, and resumable batch order."""
import shutil

import h5py
import numpy as np
import pytest
import torch

from policy_fixtures import TINY_OVERRIDES, synthetic_dataset
from star_policy.model.config import load_config
from star_policy.model.tokenizer import BuiltinTokenizer
from star_policy.training.data import (ChunkDataset, StepBatchSampler, chunk_targets, collate,
                                       dataset_norm_stats)
from star_msgs_py.contract import SIDES
from star_teleop.dataset import layout
from star_teleop.dataset.norm_stats import load_norm_stats
from star_teleop.dataset.reader import episode_paths, read_state_action


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    return synthetic_dataset(tmp_path_factory.mktemp("policy_data"), episodes=2, seconds=2.0)


@pytest.fixture(scope="module")
def dataset(dataset_dir):
    cfg = load_config("tiny", overrides=TINY_OVERRIDES)
    return ChunkDataset(dataset_dir, cfg, BuiltinTokenizer(), dataset_norm_stats(dataset_dir))


def _episode_arrays(frames=12):
    rng = np.random.default_rng(0)
    state = np.zeros((frames, 64), np.float32)
    state[:, :34] = rng.uniform(-0.5, 0.5, (frames, 34))
    for s in (slice(3, 7), slice(10, 14)):
        q = rng.normal(size=(frames, 4))
        state[:, s] = q / np.linalg.norm(q, axis=1, keepdims=True)
    action = state + np.pad(rng.normal(0, 0.01, (frames, 34)), ((0, 0), (0, 30))).astype(np.float32)
    for s in (slice(3, 7), slice(10, 14)):
        action[:, s] /= np.linalg.norm(action[:, s], axis=1, keepdims=True)
    forces = rng.uniform(0, 3, (frames, 2, 268)).astype(np.float32)
    return state, action, forces


def test_chunk_in_the_middle_is_the_recorded_targets_and_all_valid():
    state, action, forces = _episode_arrays(frames=80)
    chunk, valid, future = chunk_targets(action, forces, 5, horizon=50)
    assert chunk.shape == (50, 64) and valid.all()
    np.testing.assert_array_equal(chunk, action[5:55])
    assert future.shape == (2, 50, 268)
    np.testing.assert_array_equal(future[:, 0], forces[6])       # step 1 = the next frame
    np.testing.assert_array_equal(future[:, 49], forces[55])


def test_chunk_past_the_end_repeats_the_last_action_and_masks_it():
    state, action, forces = _episode_arrays(frames=12)
    t = 8
    chunk, valid, future = chunk_targets(action, forces, t, horizon=50)
    np.testing.assert_array_equal(valid, np.arange(50) < 4)         # frames 8..11 exist
    np.testing.assert_array_equal(chunk[:4], action[8:12])
    np.testing.assert_array_equal(chunk[4:], np.repeat(action[11:12], 46, 0))
    np.testing.assert_array_equal(future[:, 2], forces[11])         # t+3 = 11 is the last frame
    np.testing.assert_array_equal(future[:, 3:], np.repeat(forces[11][:, None], 47, 1))
    _, valid, _ = chunk_targets(action, forces, 11, horizon=50)
    assert valid.sum() == 1                                          # the last frame: itself only
    with pytest.raises(IndexError):
        chunk_targets(action, forces, 12)


def test_dataset_samples_every_frame_with_model_inputs_and_normalized_targets(dataset, dataset_dir):
    paths = episode_paths(dataset_dir)
    lengths = [len(read_state_action(p)[0]) for p in paths]
    assert len(dataset) == sum(lengths)
    assert dataset.locate(lengths[0]) == (1, 0)
    assert dataset.locate(lengths[0] - 1) == (0, lengths[0] - 1)
    last = dataset[len(dataset) - 1]
    cfg = dataset.cfg
    assert last.observation.images.shape == (1, 3, 3, cfg.vision.image_size, cfg.vision.image_size)
    assert last.observation.tactile.shape == (1, 2, 224, 224, 3)
    assert last.observation.tactile_gate.dtype == torch.bool
    assert last.action_valid.sum() == 1 and last.future_forces.shape == (1, 2, 50, 268)
    state, action = read_state_action(paths[1])
    stats = dataset.norm_stats
    expect = stats.action.normalize(action[-1:].repeat(50, 0), stats.mode)
    np.testing.assert_allclose(last.actions[0].numpy(), expect, atol=1e-5)
    batch = collate([dataset[0], dataset[5], last])
    batch.observation.to("cpu")
    assert batch.actions.shape == (3, 50, 64) and batch.observation.tokens.shape == (3, 224)


def test_episode_samples_are_each_episodes_frames_in_order(dataset):
    spans = [dataset.episode_samples(e) for e in range(len(dataset.episodes))]
    assert spans[0].start == 0 and spans[-1].stop == len(dataset)
    for e, span in enumerate(spans):
        assert len(span) == len(dataset.episodes[e].state)
        assert [dataset.locate(i) for i in span] == [(e, t) for t in range(len(span))]


def stored_tactile(dataset, index):
    e, t = dataset.locate(index)
    return np.stack([dataset.files[e][layout.tactile_image_key(s)][t] for s in SIDES])


def test_tactile_images_drawn_from_the_forces_are_the_stored_ones(dataset):
    assert all(e.tactile_from_forces for e in dataset.episodes)
    assert any(e.forces.max() > 0 for e in dataset.episodes)
    for index in range(0, len(dataset), 5):
        np.testing.assert_array_equal(dataset.raw_observation(index).tactile_images,
                                      stored_tactile(dataset, index))


def test_tactile_images_that_are_not_the_forces_images_are_read_from_the_file(dataset_dir, tmp_path):
    copy = tmp_path / "edited"
    shutil.copytree(dataset_dir, copy)
    path = episode_paths(copy)[0]
    with h5py.File(path, "r+") as h5:
        image = h5[layout.tactile_image_key("left")]
        image[...] = image[...] * 0.5             # not what the layout makes of the forces
    cfg = load_config("tiny", overrides=TINY_OVERRIDES)
    edited = ChunkDataset(copy, cfg, BuiltinTokenizer(), dataset_norm_stats(copy))
    assert not edited.episodes[0].tactile_from_forces
    assert all(e.tactile_from_forces for e in edited.episodes[1:])
    np.testing.assert_array_equal(edited.raw_observation(3).tactile_images, stored_tactile(edited, 3))


def test_norm_stats_are_the_datasets_state_and_action_chunks(dataset_dir):
    stats = dataset_norm_stats(dataset_dir)
    doc = load_norm_stats(dataset_dir / "norm_stats.json")
    np.testing.assert_allclose(stats.action.q99, doc["action_chunk"]["q99"], rtol=1e-6)
    np.testing.assert_allclose(stats.state.q01, doc["state"]["q01"], rtol=1e-6)
    assert stats.mode == "quantile"
    with pytest.raises(FileNotFoundError, match="star-export"):
        dataset_norm_stats(dataset_dir / "episodes")


def test_statistics_from_before_absolute_targets_are_refused(dataset_dir, tmp_path):
    import json
    import shutil

    old = tmp_path / "old"
    shutil.copytree(dataset_dir, old)
    doc = json.loads((old / "norm_stats.json").read_text())
    (old / "norm_stats.json").write_text(json.dumps({**doc, "version": 2}))
    with pytest.raises(ValueError, match=r"version 2: .* export the dataset again"):
        dataset_norm_stats(old)


def test_per_step_action_stats_normalize_each_chunk_step_by_its_own_spread(dataset_dir):
    """action_stats per_step: (50, 64) statistics; step k's are those of every frame's step k
    (exact: the synthetic dataset is far below the reservoir size), and a training target's
    step k is normalized with them."""
    stats = dataset_norm_stats(dataset_dir, action_stats="per_step")
    assert stats.action.q01.shape == (50, 64)
    rows = {k: [] for k in range(50)}
    for path in episode_paths(dataset_dir):
        _, action = read_state_action(path)
        for t in range(len(action)):
            chunk = action[t:t + 50]
            for k in range(len(chunk)):
                rows[k].append(chunk[k])
    for k in (0, 9, 49):
        np.testing.assert_allclose(stats.action.q99[k], np.quantile(np.array(rows[k]), 0.99, axis=0),
                                   atol=1e-6)
    cfg = load_config("tiny", overrides=TINY_OVERRIDES)
    per_step = ChunkDataset(dataset_dir, cfg, BuiltinTokenizer(), stats)
    e, t = per_step.locate(3)
    episode = per_step.episodes[e]
    chunk, _, _ = chunk_targets(episode.action, episode.forces, t, 50)
    np.testing.assert_allclose(per_step[3].actions[0].numpy(),
                               stats.action.normalize(chunk, "quantile"), rtol=1e-5, atol=1e-6)
    centre, half = (stats.action.q01[7] + stats.action.q99[7]) / 2, (stats.action.q99[7] - stats.action.q01[7]) / 2
    np.testing.assert_allclose(per_step[3].actions[0, 7].numpy(),
                               (chunk[7] - centre) / np.maximum(half, 1e-6), rtol=1e-4, atol=1e-5)


def test_batch_order_is_seeded_per_step_and_each_epoch_is_a_permutation():
    full = StepBatchSampler(10, 4, seed=3, steps=10)
    batches = list(full)
    flat = [i for b in batches for i in b]
    assert sorted(flat[:10]) == list(range(10)) and sorted(flat[10:20]) == list(range(10))
    assert flat[:10] != flat[10:20]                                   # epochs reshuffle
    resumed = list(StepBatchSampler(10, 4, seed=3, steps=10, start_step=6))
    assert resumed == batches[6:] and len(StepBatchSampler(10, 4, 3, 10, 6)) == 4
    assert list(StepBatchSampler(10, 4, seed=4, steps=10)) != batches
