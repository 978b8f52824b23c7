"""The attention mask of DESIGN section 6: rule table, gate, global token, fully masked rows."""
from __future__ import annotations

import numpy as np
import torch

from model_fixtures import observation, tiny_model
from star_policy.model.attention_mask import NO_HAND, TokenKind, Tokens, allowed_keys, build_mask
from star_policy.model.gemma import AttentionMask, attend

I, P, G, L, A = (TokenKind.IMAGE, TokenKind.TACTILE_PATCH, TokenKind.TACTILE_GLOBAL,
                 TokenKind.LANGUAGE, TokenKind.ACTION)


def _tokens(kinds, hands, valid) -> Tokens:
    n = len(kinds)
    as_row = lambda values, dtype: torch.tensor([values], dtype=dtype)  # noqa: E731
    return Tokens(torch.zeros(1, n, 0), as_row([int(k) for k in kinds], torch.long),
                  as_row(hands, torch.long), torch.arange(n)[None], as_row(valid, torch.bool))


def test_mask_table_matches_the_design_rules():
    # image, left global, left patch on, left patch off, right global, right patch on,
    # language, language padding, action, action
    kinds = [I, G, P, P, G, P, L, L, A, A]
    hands = [NO_HAND, 0, 0, 0, 1, 1, NO_HAND, NO_HAND, NO_HAND, NO_HAND]
    valid = [1, 1, 1, 0, 1, 1, 1, 0, 1, 1]
    t = _tokens(kinds, hands, valid)
    got = allowed_keys(t, t)[0].int().tolist()
    expected = [
        # keys: I  Gl Pl Pl- Gr Pr L  L- A  A
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # image: whole valid prefix, globals included
        [0, 1, 1, 0, 0, 0, 0, 0, 0, 0],  # left global: own hand's active tactile only
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # left active patch
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # left inactive patch: a query like the others
        [0, 0, 0, 0, 1, 1, 0, 0, 0, 0],  # right global
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # right patch
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # language
        [1, 1, 1, 0, 1, 1, 1, 0, 0, 0],  # language padding (query only)
        [1, 1, 1, 0, 1, 1, 1, 0, 1, 1],  # action: active prefix and every action
        [1, 1, 1, 0, 1, 1, 1, 0, 1, 1],
    ]
    assert got == expected


def test_fully_masked_rows_give_zero_attention_not_nan():
    allowed = torch.tensor([[[True, False], [False, False]]])
    mask = AttentionMask.build(allowed)
    q = torch.randn(1, 2, 2, 8)
    kv = torch.randn(1, 1, 2, 8)
    out = attend(q, kv, kv, mask)
    assert torch.isfinite(out).all()
    assert torch.equal(out[:, :, 1], torch.zeros_like(out[:, :, 1]))
    assert torch.allclose(out[:, :, 0], kv[:, :, 0].expand(1, 2, 8), atol=1e-6)


def test_mask_tactile_at_inference_has_rows_without_keys_and_stays_finite():
    model = tiny_model(recipe={"mask_tactile_at_inference": True})
    obs = observation(model.cfg, batch=1)
    prefix = model.embed_prefix(obs, inference=True)
    assert build_mask(prefix, prefix).empty_rows is not None   # the globals see nothing
    assert torch.isfinite(model.sample_actions(obs, seed=0, compact_prefix=False)).all()
    assert torch.isfinite(model.sample_actions(obs, seed=0, use_cache=False)).all()


def _perturb_inactive_patches(prefix: Tokens, seed: int = 1) -> Tokens:
    inactive = (prefix.kind == TokenKind.TACTILE_PATCH) & ~prefix.valid
    assert int(inactive.sum()) > 100
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(prefix.embeddings.shape, generator=g) * 10.0
    emb = torch.where(inactive[..., None], prefix.embeddings + noise, prefix.embeddings)
    return Tokens(emb, prefix.kind, prefix.hand, prefix.positions, prefix.valid), inactive


def test_inactive_tactile_patch_tokens_change_nothing():
    model = tiny_model()
    obs = observation(model.cfg, batch=2, fraction=0.1)
    x = torch.randn(2, 50, 64)
    tau = torch.tensor([0.3, 0.8])
    with torch.no_grad():
        prefix = model.embed_prefix(obs)
        perturbed, inactive = _perturb_inactive_patches(prefix)
        out_a, v_a = model._joint(prefix, x, tau)
        out_b, v_b = model._joint(perturbed, x, tau)
        cached_a = model.velocity_cached(model.encode_prefix(prefix), x, tau)
        cached_b = model.velocity_cached(model.encode_prefix(perturbed), x, tau)
    assert torch.equal(v_a, v_b)
    assert torch.equal(cached_a, cached_b)
    assert torch.equal(out_a[~inactive], out_b[~inactive])


def test_without_sttr_inactive_patches_do_change_the_actions():
    model = tiny_model(recipe={"sparse_tactile": False})
    obs = observation(model.cfg, batch=1, fraction=0.1)
    x, tau = torch.randn(1, 50, 64), torch.tensor([0.5])
    with torch.no_grad():
        prefix = model.embed_prefix(obs)
        assert bool(prefix.valid[prefix.kind == TokenKind.TACTILE_PATCH].all())
        inactive = torch.zeros_like(prefix.valid)
        inactive[prefix.kind == TokenKind.TACTILE_PATCH] = ~obs.tactile_gate.reshape(-1)
        emb = torch.where(inactive[..., None], prefix.embeddings * 5.0, prefix.embeddings)
        perturbed = Tokens(emb, prefix.kind, prefix.hand, prefix.positions, prefix.valid)
        assert not torch.allclose(model._joint(prefix, x, tau)[1], model._joint(perturbed, x, tau)[1])


def _global_outputs(model, obs, x=None, tau=None) -> torch.Tensor:
    with torch.no_grad():
        prefix = model.embed_prefix(obs)
        if x is None:
            out, _, _ = model.decoder(prefix.embeddings, None, model._mask(prefix, prefix),
                                      prefix.positions)
        else:
            out, _ = model._joint(prefix, x, tau)
    return out[prefix.kind == TokenKind.TACTILE_GLOBAL]


def test_global_token_output_ignores_action_inputs():
    model = tiny_model()
    obs = observation(model.cfg, batch=1)
    a = _global_outputs(model, obs, torch.randn(1, 50, 64), torch.tensor([0.1]))
    b = _global_outputs(model, obs, torch.randn(1, 50, 64) * 3, torch.tensor([0.9]))
    assert torch.equal(a, b)


def test_global_token_sees_only_its_own_hand_within_a_layer():
    """Depth 1: the global token's output depends on its own hand's tactile tokens only."""
    model = tiny_model(backbone={"depth": 1}, expert={"depth": 1})
    obs = observation(model.cfg, batch=1, seed=0)
    base = _global_outputs(model, obs)
    other = observation(model.cfg, batch=1, seed=5)      # other images, prompt and contact
    changed = observation(model.cfg, batch=1, seed=0)
    changed.images, changed.tokens, changed.token_mask = other.images, other.tokens, other.token_mask
    assert torch.equal(_global_outputs(model, changed), base)
    changed.tactile = changed.tactile.clone()
    changed.tactile[:, 1] = other.tactile[:, 1]                # the right hand only
    changed.tactile_gate = changed.tactile_gate.clone()
    changed.tactile_gate[:, 1] = other.tactile_gate[:, 1]
    out = _global_outputs(model, changed)
    assert torch.equal(out[0], base[0])                         # left global unchanged
    assert not torch.allclose(out[1], base[1])                  # right global follows its hand


def test_from_layer_two_the_global_token_hears_vision_through_its_patches():
    """Documents the design: patch tokens attend to vision, the global token attends to them."""
    model = tiny_model()
    assert model.cfg.backbone.depth >= 2
    obs = observation(model.cfg, batch=1, seed=0)
    changed = observation(model.cfg, batch=1, seed=0)
    changed.images = observation(model.cfg, batch=1, seed=5).images
    assert not torch.allclose(_global_outputs(model, obs), _global_outputs(model, changed))


def test_isolated_tactile_keeps_the_global_token_tactile_only_at_every_depth():
    model = tiny_model(recipe={"isolate_tactile": True})
    assert model.cfg.backbone.depth >= 2
    obs = observation(model.cfg, batch=1, seed=0)
    other = observation(model.cfg, batch=1, seed=5)
    changed = observation(model.cfg, batch=1, seed=0)
    changed.images, changed.tokens, changed.token_mask = other.images, other.tokens, other.token_mask
    base = _global_outputs(model, obs, torch.randn(1, 50, 64), torch.tensor([0.2]))
    assert torch.equal(_global_outputs(model, changed, torch.randn(1, 50, 64), torch.tensor([0.7])),
                       base)
    changed.tactile = changed.tactile.clone()
    changed.tactile[:, 1] = other.tactile[:, 1]
    changed.tactile_gate = changed.tactile_gate.clone()
    changed.tactile_gate[:, 1] = other.tactile_gate[:, 1]
    out = _global_outputs(model, changed)
    assert torch.equal(out[0], base[0]) and not torch.allclose(out[1], base[1])
    # Vision, language and actions still read the tactile tokens: the actions depend on touch.
    x, tau = torch.randn(1, 50, 64), torch.tensor([0.5])
    with torch.no_grad():
        assert not torch.allclose(model._joint(model.embed_prefix(obs), x, tau)[1],
                                  model._joint(model.embed_prefix(changed), x, tau)[1])


def test_positions_do_not_depend_on_the_gate():
    model = tiny_model()
    a = model.embed_prefix(observation(model.cfg, batch=1, fraction=0.05, seed=0))
    b = model.embed_prefix(observation(model.cfg, batch=1, fraction=0.6, seed=0))
    assert not torch.equal(a.valid, b.valid)
    assert torch.equal(a.positions, b.positions)
    assert np.array_equal(a.positions[0].numpy(), np.arange(len(a)))
