"""Cached 10-step Euler sampling: same actions as recomputing, seeded, fp32 and bf16, safe inputs."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from model_fixtures import observation, raw_observation, tiny_model
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.vectors import ACTIVE_DIM
from star_policy.model.errors import PromptTooLongError
from star_policy.model.normalization import NormStats
from star_policy.model.policy import VTLAPolicy
from star_policy.model.tokenizer import BuiltinTokenizer


@pytest.fixture(scope="module")
def model():
    return tiny_model()


def test_cached_and_uncached_sampling_agree(model):
    obs = observation(model.cfg, batch=3, fraction=0.15)   # different contact per sample
    cached = model.sample_actions(obs, seed=7)
    dense_cached = model.sample_actions(obs, seed=7, compact_prefix=False)
    recomputed = model.sample_actions(obs, seed=7, use_cache=False)
    assert cached.shape == (3, 50, 64) and cached.dtype == torch.float32
    assert (cached - recomputed).abs().max() <= 1e-5
    assert (dense_cached - recomputed).abs().max() <= 1e-5
    assert cached.abs().max() > 0.1      # the flow moved the noise


def test_the_prefix_cache_is_reused_unchanged(model):
    obs = observation(model.cfg, batch=1)
    with torch.no_grad():
        cache = model.encode_prefix(model.embed_prefix(obs, inference=True).select_valid())
        before = [(k.clone(), v.clone()) for k, v in cache.kv]
        x = torch.randn(1, 50, 64)
        for step in range(3):
            x = x + 0.1 * model.velocity_cached(cache, x, torch.tensor([0.1 * step]))
    assert len(cache.kv) == model.cfg.backbone.depth
    for (k0, v0), (k1, v1) in zip(before, cache.kv):
        assert k0.shape == k1.shape and torch.equal(k0, k1) and torch.equal(v0, v1)


def test_noise_is_seeded(model):
    obs = observation(model.cfg, batch=1)
    a, b = model.sample_actions(obs, seed=3), model.sample_actions(obs, seed=3)
    assert torch.equal(a, b)
    assert not torch.allclose(a, model.sample_actions(obs, seed=4))
    noise = torch.randn(1, 50, 64, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a, model.sample_actions(obs, noise=noise))


def test_padding_dims_stay_zero(model):
    actions = model.sample_actions(observation(model.cfg, batch=2), seed=0)
    assert torch.count_nonzero(actions[..., ACTIVE_DIM:]) == 0


def test_num_steps_is_the_euler_step_count(model):
    obs = observation(model.cfg, batch=1)
    one = model.sample_actions(obs, num_steps=1, seed=0)
    with torch.no_grad():
        noise = torch.randn(1, 50, 64, generator=torch.Generator().manual_seed(0)) * model.action_mask
        prefix = model.embed_prefix(obs, inference=True)
        expected = noise + model._joint(prefix, noise, torch.zeros(1))[1]
    assert torch.allclose(one, expected, atol=1e-5)
    with pytest.raises(ValueError, match="num_steps"):
        model.sample_actions(obs, num_steps=0)


def test_bf16_sampling_tracks_fp32():
    fp32 = tiny_model()
    bf16 = tiny_model().to(torch.bfloat16)
    obs = observation(fp32.cfg, batch=1)
    a = fp32.sample_actions(obs, seed=0)
    b = bf16.sample_actions(obs, seed=0)
    assert b.dtype == torch.float32 and torch.isfinite(b).all()
    assert (a - b).abs().max() < 0.05 * a.abs().max()
    cached, recomputed = b, bf16.sample_actions(obs, seed=0, use_cache=False)
    assert (cached - recomputed).abs().max() < 0.05 * a.abs().max()


def test_bad_observations_are_refused_with_the_field_named(model):
    good = observation(model.cfg, batch=1)
    cases = {
        "images": (torch.zeros(1, 2, 3, 224, 224), ShapeError),
        "tactile": (torch.full((1, 2, 224, 224, 3), float("nan")), NonFiniteError),
        "tactile_gate": (torch.ones(1, 2, 196, dtype=torch.float32), ShapeError),
        "tokens": (torch.full((1, model.cfg.max_token_len), 10_000), ShapeError),
    }
    for field, (value, error) in cases.items():
        bad = observation(model.cfg, batch=1)
        setattr(bad, field, value)
        with pytest.raises(error, match=field):
            model.sample_actions(bad, seed=0)
    bad = observation(model.cfg, batch=1)
    bad.images = bad.images.clone()
    bad.images[0, 0, 0, 0, 0] = float("inf")
    with pytest.raises(NonFiniteError, match="images"):
        model.sample_actions(bad)
    assert torch.isfinite(model.sample_actions(good, seed=0)).all()


def test_policy_refuses_bad_raw_inputs(model):
    policy = VTLAPolicy(model, BuiltinTokenizer(), NormStats.identity())
    rng = np.random.default_rng(0)
    raw = raw_observation(rng)
    actions = policy.infer(raw.images, raw.tactile_images, raw.state, raw.instruction, seed=0)
    assert actions.shape == (50, 64) and actions.dtype == np.float32
    assert not actions[:, ACTIVE_DIM:].any()

    def infer(**change):
        kwargs = dict(images=raw.images, tactile_images=raw.tactile_images, state=raw.state,
                      instruction=raw.instruction) | change
        return policy.infer(**kwargs, seed=0)

    nan_state = raw.state.copy()
    nan_state[3] = np.nan
    with pytest.raises(NonFiniteError, match="state"):
        infer(state=nan_state)
    with pytest.raises(ShapeError, match="state"):
        infer(state=raw.state[:34])
    with pytest.raises(ShapeError, match="missing camera"):
        infer(images={k: v for k, v in raw.images.items() if k != "head_camera"})
    with pytest.raises(ShapeError, match="uint8"):
        infer(images={k: v.astype(np.float32) for k, v in raw.images.items()})
    with pytest.raises(ShapeError, match="tactile_images"):
        infer(tactile_images=raw.tactile_images[:1])
    with pytest.raises(PromptTooLongError, match="instruction"):
        infer(instruction="grasp " * 40)
    np.testing.assert_array_equal(infer(), actions)    # nothing above changed the policy
