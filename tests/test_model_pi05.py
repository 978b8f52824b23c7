"""The pi0.5 converter (model/pi05.py, star-convert-pi05) on a reduced-size pi0.5 state dict.

The published file is generated here under openpi's PyTorch names (its conversion script,
``examples/convert_jax_model_to_pytorch.py``; LeRobot adds ``model.``) with the paper preset's
structure shrunk in width and depth. ``openpi_velocity`` restates openpi's ``PI0Pytorch``
(pi05) forward on those published tensors -- separate q/k/v, transformers' rotate-half RoPE,
Gemma RMSNorm / adaRMS, time ``t = 1 - tau``, positions ``cumsum(pad) - 1``, velocity
``eps - a`` -- and the converted VTLA model must sample the same actions.
"""
from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from star_policy.convert_pi05 import convert_pi05, main
from star_policy.model.checkpoint import load_checkpoint
from star_policy.model.config import load_config
from star_policy.model.errors import CheckpointMismatchError
from star_policy.model.flow import time_embedding
from star_policy.model.pi05 import TACTILE_PREFIXES, time_flip
from star_policy.model.vtla import Observation
from safetensors.torch import save_file

SMALL = {"vision": {"image_size": 28, "encoder": {"patch_size": 14, "width": 32, "depth": 2,
                                                  "mlp_dim": 48, "num_heads": 2}},
         "tactile": {"encoder": {"patch_size": 16, "width": 16, "depth": 1, "mlp_dim": 32,
                                 "num_heads": 2}},
         "backbone": {"width": 32, "depth": 2, "mlp_dim": 64, "num_heads": 2, "num_kv_heads": 1,
                      "head_dim": 16},
         "expert": {"width": 24, "depth": 2, "mlp_dim": 40, "num_heads": 2, "num_kv_heads": 1,
                    "head_dim": 16},
         "vocab_size": 515, "max_token_len": 12, "recipe": {"vtp_init": False}}
NO_TACTILE = {"recipe": {"use_tactile": False, "future_tactile": "none"}}
PI05_ACTIONS = 32
PG = "paligemma_with_expert.paligemma.model."
EXP = "paligemma_with_expert.gemma_expert.model."


def small_paper(**overrides):
    from star_policy.model.config import merge
    return load_config("paper", overrides=merge(SMALL, overrides))


# -- the published file -----------------------------------------------------------------------
def published_pi05(cfg, seed: int = 0) -> dict[str, torch.Tensor]:
    """A random pi0.5 state dict under openpi's names, with ``cfg``'s sizes (action dim 32)."""
    g = torch.Generator().manual_seed(seed)
    out: dict[str, torch.Tensor] = {}

    def put(name: str, *shape: int, scale: float = 0.2, base: float = 0.0) -> None:
        out[name] = base + scale * torch.randn(*shape, generator=g)

    v, b, e = cfg.vision.encoder, cfg.backbone, cfg.expert
    vm = PG + "vision_tower.vision_model."
    put(vm + "embeddings.patch_embedding.weight", v.width, 3, v.patch_size, v.patch_size)
    put(vm + "embeddings.patch_embedding.bias", v.width)
    put(vm + "embeddings.position_embedding.weight", cfg.vision.tokens_per_view, v.width)
    for i in range(v.depth):
        layer = f"{vm}encoder.layers.{i}."
        for n in ("q_proj", "k_proj", "v_proj", "out_proj"):
            put(f"{layer}self_attn.{n}.weight", v.width, v.width)
            put(f"{layer}self_attn.{n}.bias", v.width)
        for n in ("layer_norm1", "layer_norm2"):
            put(f"{layer}{n}.weight", v.width, base=1.0)
            put(f"{layer}{n}.bias", v.width)
        put(f"{layer}mlp.fc1.weight", v.mlp_dim, v.width)
        put(f"{layer}mlp.fc1.bias", v.mlp_dim)
        put(f"{layer}mlp.fc2.weight", v.width, v.mlp_dim)
        put(f"{layer}mlp.fc2.bias", v.width)
    put(vm + "post_layernorm.weight", v.width, base=1.0)
    put(vm + "post_layernorm.bias", v.width)
    put(PG + "multi_modal_projector.linear.weight", b.width, v.width)
    put(PG + "multi_modal_projector.linear.bias", b.width)
    put(PG + "language_model.embed_tokens.weight", cfg.vocab_size, b.width, scale=0.05)
    for prefix, s, adaptive in ((PG + "language_model.", b, False), (EXP, e, True)):
        for i in range(s.depth):
            layer = f"{prefix}layers.{i}."
            put(layer + "self_attn.q_proj.weight", s.num_heads * s.head_dim, s.width)
            put(layer + "self_attn.k_proj.weight", s.num_kv_heads * s.head_dim, s.width)
            put(layer + "self_attn.v_proj.weight", s.num_kv_heads * s.head_dim, s.width)
            put(layer + "self_attn.o_proj.weight", s.width, s.num_heads * s.head_dim)
            put(layer + "mlp.gate_proj.weight", s.mlp_dim, s.width)
            put(layer + "mlp.up_proj.weight", s.mlp_dim, s.width)
            put(layer + "mlp.down_proj.weight", s.width, s.mlp_dim)
        norms = [f"{prefix}layers.{i}.{n}" for i in range(s.depth)
                 for n in ("input_layernorm", "post_attention_layernorm")] + [prefix + "norm"]
        for n in norms:
            if adaptive:
                put(n + ".dense.weight", 3 * s.width, e.width, scale=0.1)
                put(n + ".dense.bias", 3 * s.width, scale=0.1)
            else:
                put(n + ".weight", s.width, scale=0.1)
    put("action_in_proj.weight", e.width, PI05_ACTIONS)
    put("action_in_proj.bias", e.width)
    put("action_out_proj.weight", PI05_ACTIONS, e.width)
    put("action_out_proj.bias", PI05_ACTIONS)
    for n in ("time_mlp_in", "time_mlp_out"):
        put(n + ".weight", e.width, e.width)
        put(n + ".bias", e.width)
    out["paligemma_with_expert.gemma_expert.lm_head.weight"] = torch.zeros(cfg.vocab_size, e.width)
    return out


# -- openpi's forward, restated on the published tensors ----------------------------------------
def _linear(p, name, x, bias=True):
    return F.linear(x, p[name + ".weight"], p.get(name + ".bias") if bias else None)


def _siglip(p, images, heads: int):
    vm = PG + "vision_tower.vision_model."
    patch = p[vm + "embeddings.patch_embedding.weight"]
    x = F.conv2d(images, patch, p[vm + "embeddings.patch_embedding.bias"], stride=patch.shape[-1])
    x = x.flatten(2).transpose(1, 2) + p[vm + "embeddings.position_embedding.weight"]
    layer_ids = sorted({int(k.split(".")[7]) for k in p if k.startswith(vm + "encoder.layers.")})
    for i in layer_ids:
        a = f"{vm}encoder.layers.{i}."
        ln = lambda n, t: F.layer_norm(t, t.shape[-1:], p[a + n + ".weight"], p[a + n + ".bias"], 1e-6)
        h = ln("layer_norm1", x)
        q, k, v = (_linear(p, f"{a}self_attn.{n}_proj", h).unflatten(-1, (heads, -1)).transpose(1, 2)
                   for n in "qkv")
        att = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).flatten(2)
        x = x + _linear(p, a + "self_attn.out_proj", att)
        x = x + _linear(p, a + "mlp.fc2", F.gelu(_linear(p, a + "mlp.fc1", ln("layer_norm2", x)), approximate="tanh"))
    x = F.layer_norm(x, x.shape[-1:], p[vm + "post_layernorm.weight"], p[vm + "post_layernorm.bias"], 1e-6)
    return _linear(p, PG + "multi_modal_projector.linear", x)


def _rms(p, name, x, cond):
    normed = x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + 1e-6)
    if cond is None:
        return normed * (1 + p[name + ".weight"]), None
    scale, shift, gate = _linear(p, name + ".dense", cond)[:, None].chunk(3, dim=-1)
    return normed * (1 + scale) + shift, gate


def _rotate_half(x):
    x1, x2 = x.chunk(2, dim=-1)
    return torch.cat([-x2, x1], dim=-1)


def openpi_velocity(p, cfg, images, image_mask, tokens, token_mask, x_t, t):
    """openpi's v_t = eps - a at openpi time ``t`` (B,), for (B, H, 32) noisy actions."""
    b = images.shape[0]
    embs, pads = [], []
    for view in range(images.shape[1]):
        emb = _siglip(p, images[:, view], cfg.vision.encoder.num_heads)
        embs.append(emb)
        pads.append(image_mask[:, view:view + 1].expand(b, emb.shape[1]))
    lang = F.embedding(tokens, p[PG + "language_model.embed_tokens.weight"])
    embs.append(lang * math.sqrt(lang.shape[-1]))
    pads.append(token_mask)
    prefix, prefix_pad = torch.cat(embs, 1), torch.cat(pads, 1)
    e = cfg.expert.width
    fraction = torch.linspace(0.0, 1.0, e // 2, dtype=torch.float64)
    period = 4e-3 * (4.0 / 4e-3) ** fraction
    angles = (2 * math.pi / period)[None] * t.double()[:, None]
    temb = torch.cat([angles.sin(), angles.cos()], 1).float()
    cond = F.silu(_linear(p, "time_mlp_out", F.silu(_linear(p, "time_mlp_in", temb))))
    suffix = _linear(p, "action_in_proj", x_t)
    h = suffix.shape[1]
    pad = torch.cat([prefix_pad, torch.ones(b, h, dtype=torch.bool)], 1)
    ar = torch.tensor([0] * prefix.shape[1] + [1] + [0] * (h - 1))
    cum = torch.cumsum(ar, 0)
    allowed = (cum[None, None, :] <= cum[None, :, None]) & pad[:, None, :] & pad[:, :, None]
    bias = torch.where(allowed, 0.0, -2.3819763e38)[:, None]
    pos = torch.cumsum(pad.long(), 1) - 1
    hd = cfg.backbone.head_dim
    inv_freq = 1.0 / (10000 ** (torch.arange(0, hd, 2).float() / hd))
    freqs = pos.float()[..., None] * inv_freq
    cos, sin = torch.cat([freqs, freqs], -1).cos()[:, None], torch.cat([freqs, freqs], -1).sin()[:, None]
    streams = [(prefix, PG + "language_model.", None), (suffix, EXP, cond)]
    for i in range(cfg.backbone.depth):
        qs, ks, vs, gates, xs = [], [], [], [], []
        for x, root, c in streams:
            a = f"{root}layers.{i}."
            hn, gate = _rms(p, a + "input_layernorm", x, c)
            proj = lambda n: _linear(p, f"{a}self_attn.{n}_proj", hn, bias=False).unflatten(-1, (-1, hd)).transpose(1, 2)
            qs.append(proj("q")); ks.append(proj("k")); vs.append(proj("v")); gates.append(gate)
        q, k, v = torch.cat(qs, 2), torch.cat(ks, 2), torch.cat(vs, 2)
        q, k = q * cos + _rotate_half(q) * sin, k * cos + _rotate_half(k) * sin
        k = k.repeat_interleave(q.shape[1] // k.shape[1], 1)
        v = v.repeat_interleave(q.shape[1] // v.shape[1], 1)
        weights = torch.softmax(q @ k.transpose(-1, -2) * hd ** -0.5 + bias, -1)
        att = (weights @ v).transpose(1, 2).flatten(2)
        start = 0
        for (x, root, c), gate in zip(streams, gates):
            a, n = f"{root}layers.{i}.", x.shape[1]
            y = _linear(p, a + "self_attn.o_proj", att[:, start:start + n], bias=False)
            x = x + (y if gate is None else y * gate)
            hn, gate = _rms(p, a + "post_attention_layernorm", x, c)
            y = _linear(p, a + "mlp.down_proj", F.gelu(_linear(p, a + "mlp.gate_proj", hn, bias=False), approximate="tanh")
                        * _linear(p, a + "mlp.up_proj", hn, bias=False), bias=False)
            xs.append(x + (y if gate is None else y * gate))
            start += n
        streams = [(x, root, c) for x, (_, root, c) in zip(xs, streams)]
    out, _ = _rms(p, EXP + "norm", streams[1][0], cond)
    return _linear(p, "action_out_proj", out)


def openpi_sample(p, cfg, obs: Observation, noise, num_steps: int = 10):
    """openpi's Euler integration from t = 1 (noise) to 0 with dt = -1 / num_steps."""
    x, dt = noise[..., :PI05_ACTIONS], -1.0 / num_steps
    t = torch.ones(noise.shape[0])
    for _ in range(num_steps):
        x = x + dt * openpi_velocity(p, cfg, obs.images, obs.image_mask, obs.tokens,
                                     obs.token_mask, x, t)
        t = t + dt
    return x


def _observation(cfg, seed: int = 1) -> Observation:
    g = torch.Generator().manual_seed(seed)
    b, size, n = 2, cfg.vision.image_size, cfg.max_token_len
    tokens = torch.randint(3, cfg.vocab_size, (b, n), generator=g)
    token_mask = torch.arange(n)[None] < torch.tensor([[n], [5]])     # sample 1: padded prompt
    image_mask = torch.tensor([[True, True, True], [True, False, True]])   # sample 1: a view missing
    return Observation(images=torch.rand(b, 3, 3, size, size, generator=g) * 2 - 1,
                       image_mask=image_mask, tokens=tokens, token_mask=token_mask)


# -- tests ------------------------------------------------------------------------------------
def test_time_flip_maps_the_embedding_of_tau_to_that_of_one_minus_tau():
    tau = torch.tensor([0.0, 0.1, 0.55, 0.999], dtype=torch.float64)   # 1 - tau exact
    flipped = time_embedding(tau, 24).double() @ time_flip(24).T
    assert torch.allclose(flipped, time_embedding(1.0 - tau, 24).double(), atol=1e-6)
    assert not torch.allclose(flipped, time_embedding(tau, 24).double(), atol=1e-2)


def test_converted_model_samples_the_actions_of_openpi(tmp_path):
    """Image encoder, embedding, both streams, adaRMS, time, positions and sign, end to end."""
    cfg = small_paper(**NO_TACTILE)
    published = published_pi05(cfg)
    save_file(published, str(tmp_path / "model.safetensors"))
    convert_pi05(tmp_path / "model.safetensors", tmp_path / "ckpt", cfg)
    model = load_checkpoint(tmp_path / "ckpt").model
    obs = _observation(cfg)
    noise = torch.randn(2, cfg.action_horizon, cfg.action_dim, generator=torch.Generator().manual_seed(2))
    noise[..., PI05_ACTIONS:] = 0.0
    with torch.no_grad():
        expected = openpi_sample(published, cfg, obs, noise)
        cached = model.sample_actions(obs, noise=noise)
        uncached = model.sample_actions(obs, noise=noise, use_cache=False)
    assert expected.abs().max() > 0.1                      # the comparison is not between zeros
    for got in (cached, uncached):
        assert torch.allclose(got[..., :PI05_ACTIONS], expected, atol=2e-4), \
            (got[..., :PI05_ACTIONS] - expected).abs().max()
        assert torch.all(got[..., PI05_ACTIONS:] == 0.0)   # padded dims: zero weights, masked


def test_openpi_positions_skip_padding_and_missing_views():
    from star_policy.model.vtla import VTLAModel
    cfg = small_paper(**NO_TACTILE)
    model = VTLAModel(cfg).eval()
    obs = _observation(cfg)
    with torch.no_grad():
        prefix = model.embed_prefix(obs)
    views = 3 * cfg.vision.tokens_per_view
    assert prefix.positions[0, -1] == views + cfg.max_token_len - 1
    assert prefix.positions[1, views - 1] == 2 * cfg.vision.tokens_per_view - 1   # one view missing
    assert model.suffix_start(prefix).tolist() == [views + cfg.max_token_len,
                                                   2 * cfg.vision.tokens_per_view + 5]
    assert torch.equal(model.suffix_start(prefix.select_valid()), model.suffix_start(prefix))


def test_sequence_positions_do_not_match_openpi(tmp_path):
    """The position convention matters: the same weights with ``sequence`` positions differ."""
    cfg = small_paper(**NO_TACTILE, token_positions="sequence")
    published = published_pi05(cfg)
    save_file(published, str(tmp_path / "model.safetensors"))
    convert_pi05(tmp_path / "model.safetensors", tmp_path / "ckpt", cfg)
    model = load_checkpoint(tmp_path / "ckpt").model
    obs = _observation(cfg)
    noise = torch.randn(2, cfg.action_horizon, cfg.action_dim, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        diff = (model.sample_actions(obs, noise=noise)[..., :PI05_ACTIONS]
                - openpi_sample(published, cfg, obs, noise))
    assert diff[0].abs().max() < 2e-4          # sample 0 has no padding: positions agree
    assert diff[1].abs().max() > 1e-3          # sample 1's padding moves openpi's positions


def test_every_tensor_but_the_tactile_parts_comes_from_pi05(tmp_path, capsys):
    cfg = small_paper()
    published = published_pi05(cfg)
    save_file(published, str(tmp_path / "model.safetensors"))
    result = convert_pi05(tmp_path / "model.safetensors", tmp_path / "ckpt", cfg)
    assert result.initialised and all(k.startswith(TACTILE_PREFIXES) for k in result.initialised)
    assert {k.split(".")[0] for k in result.initialised} == {"tactile_encoder", "future_tactile"}
    state = load_checkpoint(tmp_path / "ckpt").model.state_dict()
    assert set(result.mapped) | set(result.initialised) == set(state)
    vlm = PG + "language_model.layers.1."
    assert torch.equal(state["decoder.vlm.1.qkv.weight"], torch.cat(
        [published[vlm + f"self_attn.{n}_proj.weight"] for n in "qkv"]))
    assert torch.equal(state["decoder.expert.0.mlp_norm.modulation.bias"],
                       published[EXP + "layers.0.post_attention_layernorm.dense.bias"])
    assert torch.equal(state["action_out.weight"][:PI05_ACTIONS], -published["action_out_proj.weight"])
    # The CLI: the same conversion in bf16, a summary line.
    assert main(["--input", str(tmp_path / "model.safetensors"), "--output", str(tmp_path / "cli"),
                 "--config", str(_yaml(tmp_path, cfg)), "--dtype", "bfloat16"]) == 0
    assert f"{len(result.mapped)} tensors" in capsys.readouterr().out
    cli = load_checkpoint(tmp_path / "cli").model.state_dict()
    assert cli["embed_tokens.weight"].dtype == torch.bfloat16
    assert torch.equal(cli["embed_tokens.weight"], state["embed_tokens.weight"].bfloat16())


def test_a_vtp_checkpoint_fills_the_tactile_vit(tmp_path):
    from star_policy.model.tactile import save_vtp_weights
    from star_policy.model.vit import ViTEncoder
    cfg = small_paper()
    save_file(published_pi05(cfg), str(tmp_path / "model.safetensors"))
    torch.manual_seed(5)
    vit = ViTEncoder(cfg.tactile.encoder)
    save_vtp_weights(vit, tmp_path / "vtp.safetensors")
    convert_pi05(tmp_path / "model.safetensors", tmp_path / "ckpt", cfg,
                 vtp_checkpoint=tmp_path / "vtp.safetensors")
    model = load_checkpoint(tmp_path / "ckpt").model
    assert all(torch.equal(v, model.tactile_encoder.vit.state_dict()[k])
               for k, v in vit.state_dict().items())


def test_lerobot_names_and_the_older_transformers_layout_convert_the_same(tmp_path):
    cfg = small_paper(**NO_TACTILE)
    published = published_pi05(cfg)
    lerobot = {"model." + k: v for k, v in published.items()}
    lerobot["model.paligemma_with_expert.paligemma.lm_head.weight"] = lerobot.pop(
        "model." + PG + "language_model.embed_tokens.weight")           # the tied copy kept
    lerobot["model." + PG + "vision_tower.vision_model.head.probe"] = torch.zeros(1, 1, 32)  # unread
    older = {k.replace(PG + "language_model.", "paligemma_with_expert.paligemma.language_model.model.")
              .replace(PG, "paligemma_with_expert.paligemma."): v for k, v in published.items()}
    states = []
    for name, tensors in (("openpi", published), ("lerobot", lerobot), ("older", older)):
        save_file(tensors, str(tmp_path / f"{name}.safetensors"))
        convert_pi05(tmp_path / f"{name}.safetensors", tmp_path / name, cfg)
        states.append(load_checkpoint(tmp_path / name).model.state_dict())
    for other in states[1:]:
        assert all(torch.equal(states[0][k], other[k]) for k in states[0])


def test_missing_misshaped_and_foreign_tensors_are_each_named(tmp_path, capsys):
    cfg = small_paper()
    published = published_pi05(cfg)
    gone = EXP + "layers.1.input_layernorm.dense.weight"
    del published[gone]
    published["time_mlp_in.weight"] = torch.zeros(7, 7)
    published["state_proj.weight"] = torch.zeros(3, 3)                # pi0, not pi0.5
    save_file(published, str(tmp_path / "bad.safetensors"))
    with pytest.raises(CheckpointMismatchError) as err:
        convert_pi05(tmp_path / "bad.safetensors", tmp_path / "ckpt", cfg)
    message = str(err.value)
    assert gone in message and "state_proj.weight" in message
    assert "time_mlp_in.weight: file (7, 7) != expected (24, 24)" in message
    assert not (tmp_path / "ckpt").exists()
    # Through the CLI: one line, exit 2.
    assert main(["--input", str(tmp_path / "bad.safetensors"), "--output", str(tmp_path / "c"),
                 "--config", str(_yaml(tmp_path, cfg))]) == 2
    assert gone in capsys.readouterr().err


def _yaml(tmp_path, cfg):
    import yaml
    path = tmp_path / "small_paper.yaml"
    path.write_text(yaml.safe_dump(cfg.to_dict()), encoding="utf-8")
    return path


def test_the_full_size_paper_preset_maps_on_the_meta_device():
    """At the real sizes (no memory: meta tensors) every non-tactile tensor is filled."""
    from star_policy.model.pi05 import convert_state, published_shapes, split_model_keys
    from star_policy.model.vtla import VTLAModel
    cfg = load_config("paper")
    published = {k: torch.empty(s, device="meta") for k, s in published_shapes(cfg).items()}
    assert published[PG + "language_model.layers.17.mlp.gate_proj.weight"].shape == (16384, 2048)
    assert published[EXP + "layers.17.input_layernorm.dense.weight"].shape == (3072, 1024)
    with torch.device("meta"):
        state = VTLAModel(cfg).state_dict()
    mapped, left = split_model_keys(state, convert_state(published, cfg))
    assert sum(state[k].numel() for k in mapped) > 3.3e9
    assert {".".join(k.split(".")[:2]) for k in left} == {
        "tactile_encoder.vit", "tactile_encoder.projector", "tactile_encoder.global_tokens",
        "future_tactile.heads"}
