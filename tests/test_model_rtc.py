"""Real-time chunking guidance on the tiny model: the paper's weights, frozen steps reproduced
exactly, plain sampling bit for bit when nothing is guided, and the overlap pulled toward the
previous chunk."""
from __future__ import annotations

import pytest
import torch

from model_fixtures import observation, tiny_model
from star_policy.model.rtc import RTCGuide, guidance_weights


@pytest.fixture(scope="module")
def model():
    return tiny_model()


def previous_chunk(model, seed=1):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(1, model.cfg.action_horizon, 64, generator=g).clamp(-1, 1) * model.action_mask


def test_weights_are_one_then_fade_then_zero():
    w = guidance_weights(50, 5, 40)
    assert torch.equal(w[:5], torch.ones(5)) and torch.equal(w[40:], torch.zeros(10))
    middle = w[5:40]
    assert bool((middle > 0).all() and (middle < 1).all())
    assert bool((middle[1:] < middle[:-1]).all())         # fading
    assert torch.equal(guidance_weights(50, 0, 0), torch.zeros(50))
    with pytest.raises(ValueError):
        guidance_weights(50, 10, 5)


@pytest.mark.parametrize("use_cache", [True, False])
def test_frozen_steps_are_reproduced_exactly(model, use_cache):
    obs = observation(model.cfg, batch=1)
    previous = previous_chunk(model)
    chunk = model.sample_actions(obs, seed=3, use_cache=use_cache,
                                 rtc=RTCGuide(previous, frozen_steps=6, overlap_steps=40))
    assert torch.equal(chunk[:, :6], previous[:, :6])
    assert not torch.equal(chunk[:, 6:], previous[:, 6:])
    assert torch.equal(chunk[..., ~model.action_mask], torch.zeros_like(chunk[..., ~model.action_mask]))


def test_zero_delay_without_overlap_is_plain_sampling(model):
    obs = observation(model.cfg, batch=1)
    plain = model.sample_actions(obs, seed=4)
    guided = model.sample_actions(obs, seed=4, rtc=RTCGuide(previous_chunk(model), 0, 0))
    assert torch.equal(plain, guided)


def test_guidance_pulls_the_overlap_toward_the_previous_chunk(model):
    obs = observation(model.cfg, batch=1)
    previous = previous_chunk(model)
    plain = model.sample_actions(obs, seed=5)
    guided = model.sample_actions(obs, seed=5, rtc=RTCGuide(previous, 0, 30))
    near = slice(0, 10)                                     # the heavily weighted steps
    plain_err = (plain[:, near] - previous[:, near]).abs().mean()
    guided_err = (guided[:, near] - previous[:, near]).abs().mean()
    assert guided_err < 0.5 * plain_err, (guided_err, plain_err)
    free = slice(40, 50)                                    # unweighted: not forced onto it
    assert not torch.allclose(guided[:, free], previous[:, free], atol=1e-2)
