"""Offline chunk errors (evaluation.offline): known offsets per dimension group come out in mm,
degrees and radians; the recorded chunk itself scores zero, holding still scores the motion."""
import numpy as np
import pytest

from policy_fixtures import TINY_OVERRIDES, synthetic_dataset
from star_msgs_py import rotations
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES
from star_policy.evaluation.offline import chunk_errors, offline_chunk_errors
from star_policy.model.config import load_config
from star_policy.model.tokenizer import BuiltinTokenizer
from star_policy.training.data import ChunkDataset, chunk_targets, dataset_norm_stats


def _chunks(n=3, horizon=8):
    rng = np.random.default_rng(0)
    chunk = np.zeros((n, horizon, 64))
    chunk[..., :34] = rng.uniform(-0.5, 0.5, (n, horizon, 34))
    for ee in EE_SLICES.values():
        q = rng.normal(size=(n, horizon, 4))
        chunk[..., ee.start + 3:ee.stop] = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return chunk


def test_known_offsets_per_group():
    recorded = _chunks()
    predicted = recorded.copy()
    left, right = EE_SLICES["left"], EE_SLICES["right"]
    predicted[..., left.start] += 0.004                    # 4 mm on the left arm, 0 on the right
    turn = np.array([0.0, 0.0, np.sin(np.radians(3.0)), np.cos(np.radians(3.0))])   # 6 deg about z
    predicted[..., right.start + 3:right.stop] = rotations.multiply(
        recorded[..., right.start + 3:right.stop], turn)
    predicted[..., HAND_SLICES["left"]] += 0.1             # every left joint 0.1 rad off
    errors = chunk_errors(predicted, recorded, np.ones(recorded.shape[:2], bool))
    assert errors.position_mm == pytest.approx(2.0, abs=1e-6)     # mean over both arms
    assert errors.rotation_deg == pytest.approx(3.0, abs=1e-4)
    assert errors.hand_rad == pytest.approx(0.05, abs=1e-6)
    assert (errors.chunks, errors.steps) == (3, 8)


def test_only_valid_and_early_steps_count():
    recorded = _chunks()
    predicted = recorded.copy()
    predicted[:, 2:, EE_SLICES["left"].start] += 1.0       # off from step 2 on
    valid = np.ones(recorded.shape[:2], bool)
    assert chunk_errors(predicted, recorded, valid, steps=2).position_mm == 0.0
    valid[:, 2:] = False
    assert chunk_errors(predicted, recorded, valid).position_mm == 0.0
    assert chunk_errors(predicted, recorded, np.ones_like(valid)).position_mm > 100.0
    with pytest.raises(ValueError, match="no valid step"):
        chunk_errors(predicted, recorded, np.zeros_like(valid))


def test_recorded_chunks_score_zero_and_holding_scores_the_motion(tmp_path):
    dataset_dir = synthetic_dataset(tmp_path, episodes=1, seconds=2.0)
    cfg = load_config("tiny", overrides=TINY_OVERRIDES)
    dataset = ChunkDataset(dataset_dir, cfg, BuiltinTokenizer(), dataset_norm_stats(dataset_dir))
    episode = dataset.episodes[0]

    def recorded(index):
        _, t = dataset.locate(index)
        return chunk_targets(episode.action, episode.forces, t)[0]

    frames = range(0, len(dataset), 7)
    out = offline_chunk_errors(recorded, dataset, frames, steps=(10, None))
    for key in (10, "all"):
        exact = out["policy"][key]
        assert exact.position_mm < 1e-3 and exact.rotation_deg < 1e-2 and exact.hand_rad < 1e-6
        assert out["hold"][key].position_mm > 0.1 or out["hold"][key].hand_rad > 1e-3
    assert out["policy"][10].chunks == len(frames) and out["policy"][10].steps == 10
