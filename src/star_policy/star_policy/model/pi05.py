"""Port openpi's pi0.5 weights (PyTorch layout, openpi / LeRobot names) into a VTLA state dict.

The published file holds ``PI0Pytorch`` (openpi) or ``PI05Policy`` (LeRobot, the same names under
``model.``): PaliGemma (SigLIP So400m/14 + Gemma-2B) as transformers names it, the Gemma-300M
action expert with adaRMS norms (``*.dense``), ``action_in_proj`` / ``action_out_proj`` and the
time MLP ``time_mlp_in`` / ``time_mlp_out``. Every one of those maps onto this model; only the
tactile parts (encoder, projector, global tokens, future-tactile heads) have no counterpart and
keep their fresh initialisation. What differs besides names and fused projections:

* time: openpi's flow time is ``t = 1 - tau`` (1 = noise). The sine-cosine embedding of
  ``1 - tau`` is a fixed linear map R of the embedding of ``tau`` (per frequency w:
  ``sin(w - w tau) = sin w cos(w tau) - cos w sin(w tau)``, ``cos(w - w tau) = cos w cos(w tau)
  + sin w sin(w tau)``), so the first time-MLP layer becomes ``W R``: exact, no model change;
* velocity: openpi predicts ``eps - a``, this model ``a - eps``: ``action_out`` is negated;
* action width: pi0.5 has 32 action dims, the contract 64 (34 active). The published 32 fill
  dims 0..31; dims 32..63 enter with zero input weights and leave with zero output weights
  (the expert starts ignoring them and predicting zero velocity there), so nothing is random;
* token positions: pi0.5 numbers tokens ``cumsum(pad_mask) - 1``; the ``paper`` preset sets
  ``token_positions: openpi`` (config.py), which does the same;
* unused: PaliGemma's lm head is tied to the embedding (either copy is accepted); the
  expert's lm head and SigLIP's pooling head, when a file has them, are never read.

Names are canonicalised first: LeRobot's ``model.`` prefix is dropped, and transformers' older
PaliGemma layout (``paligemma.language_model.model.*``, ``paligemma.vision_tower.*``) is read as
the newer one (``paligemma.model.language_model.*``) that openpi's conversion script writes.
"""
from __future__ import annotations

import math

import torch

from .config import ModelConfig
from .errors import CheckpointMismatchError

PI05_ACTION_DIM = 32                      # openpi / LeRobot ``action_dim`` / ``max_action_dim``
PALIGEMMA = "paligemma_with_expert.paligemma."
VLM = PALIGEMMA + "model.language_model."
VISION = PALIGEMMA + "model.vision_tower.vision_model."
PROJECTOR = PALIGEMMA + "model.multi_modal_projector.linear."
EXPERT = "paligemma_with_expert.gemma_expert."
EMBEDDING = VLM + "embed_tokens.weight"
TIED_EMBEDDING = PALIGEMMA + "lm_head.weight"
# Published tensors nothing reads: the expert never decodes tokens; PaliGemma reads SigLIP's
# last hidden state, never its attention-pooling head (present when ``vision_use_head``).
UNUSED = (EXPERT + "lm_head.", VISION + "head.")
# Our parameters without a pi0.5 counterpart (fresh initialisation, trained from scratch / VTP).
TACTILE_PREFIXES = ("tactile_encoder.", "future_tactile.")

Shapes = dict[str, tuple[int, ...]]
State = dict[str, torch.Tensor]


# -- names ----------------------------------------------------------------------------------------
_OLD_LAYOUT = (("paligemma.language_model.model.", "paligemma.model.language_model."),
               ("paligemma.language_model.lm_head.", "paligemma.lm_head."),
               ("paligemma.vision_tower.", "paligemma.model.vision_tower."),
               ("paligemma.multi_modal_projector.", "paligemma.model.multi_modal_projector."))


def canonical_name(key: str) -> str:
    """openpi's current name for a published key (LeRobot prefix, older transformers layout)."""
    if key.startswith("model."):
        key = key[len("model."):]
    for old, new in _OLD_LAYOUT:
        old = "paligemma_with_expert." + old
        if key.startswith(old):
            return "paligemma_with_expert." + new + key[len(old):]
    return key


def canonical_state(published: State) -> State:
    """The published tensors under canonical names; the tied lm head stands in for a missing
    embedding, and the unused tensors are dropped."""
    state = {canonical_name(k): v for k, v in published.items()}
    tied = state.pop(TIED_EMBEDDING, None)
    if tied is not None:
        state.setdefault(EMBEDDING, tied)
    return {k: v for k, v in state.items() if not k.startswith(UNUSED)}


# -- the published layout -------------------------------------------------------------------------
def published_shapes(cfg: ModelConfig, action_dim: int = PI05_ACTION_DIM) -> Shapes:
    """Every tensor a pi0.5 file must hold for a model of ``cfg``'s sizes, with its shape."""
    shapes: Shapes = {}
    v = cfg.vision.encoder
    p, d = v.patch_size, v.width
    shapes |= {VISION + "embeddings.patch_embedding.weight": (d, 3, p, p),
               VISION + "embeddings.patch_embedding.bias": (d,),
               VISION + "embeddings.position_embedding.weight": (cfg.vision.tokens_per_view, d),
               VISION + "post_layernorm.weight": (d,), VISION + "post_layernorm.bias": (d,),
               PROJECTOR + "weight": (cfg.backbone.width, d), PROJECTOR + "bias": (cfg.backbone.width,)}
    for i in range(v.depth):
        layer = f"{VISION}encoder.layers.{i}."
        for name in ("q_proj", "k_proj", "v_proj", "out_proj"):
            shapes |= {f"{layer}self_attn.{name}.weight": (d, d), f"{layer}self_attn.{name}.bias": (d,)}
        for name in ("layer_norm1", "layer_norm2"):
            shapes |= {f"{layer}{name}.weight": (d,), f"{layer}{name}.bias": (d,)}
        shapes |= {f"{layer}mlp.fc1.weight": (v.mlp_dim, d), f"{layer}mlp.fc1.bias": (v.mlp_dim,),
                   f"{layer}mlp.fc2.weight": (d, v.mlp_dim), f"{layer}mlp.fc2.bias": (d,)}
    shapes[EMBEDDING] = (cfg.vocab_size, cfg.backbone.width)
    shapes |= _gemma_shapes(VLM, cfg.backbone, cond_dim=None)
    shapes |= _gemma_shapes(EXPERT + "model.", cfg.expert, cond_dim=cfg.expert.width)
    e = cfg.expert.width
    shapes |= {"action_in_proj.weight": (e, action_dim), "action_in_proj.bias": (e,),
               "action_out_proj.weight": (action_dim, e), "action_out_proj.bias": (action_dim,),
               "time_mlp_in.weight": (e, e), "time_mlp_in.bias": (e,),
               "time_mlp_out.weight": (e, e), "time_mlp_out.bias": (e,)}
    return shapes


def _gemma_shapes(prefix: str, g, cond_dim: int | None) -> Shapes:
    """One Gemma stream: attention, gated MLP, norms (adaRMS ``dense`` when ``cond_dim``)."""
    shapes: Shapes = {}

    def norm(name: str) -> Shapes:
        if cond_dim is None:
            return {f"{name}.weight": (g.width,)}
        return {f"{name}.dense.weight": (3 * g.width, cond_dim), f"{name}.dense.bias": (3 * g.width,)}

    for i in range(g.depth):
        layer = f"{prefix}layers.{i}."
        shapes |= {f"{layer}self_attn.q_proj.weight": (g.num_heads * g.head_dim, g.width),
                   f"{layer}self_attn.k_proj.weight": (g.num_kv_heads * g.head_dim, g.width),
                   f"{layer}self_attn.v_proj.weight": (g.num_kv_heads * g.head_dim, g.width),
                   f"{layer}self_attn.o_proj.weight": (g.width, g.num_heads * g.head_dim),
                   f"{layer}mlp.gate_proj.weight": (g.mlp_dim, g.width),
                   f"{layer}mlp.up_proj.weight": (g.mlp_dim, g.width),
                   f"{layer}mlp.down_proj.weight": (g.width, g.mlp_dim)}
        shapes |= norm(layer + "input_layernorm") | norm(layer + "post_attention_layernorm")
    return shapes | norm(prefix + "norm")


def check_published(state: State, cfg: ModelConfig, what: str = "pi0.5 weights") -> None:
    """Raise :class:`CheckpointMismatchError` naming every missing, unexpected and mis-shaped
    tensor of a canonical state (:func:`canonical_state`) against :func:`published_shapes`."""
    expected = published_shapes(cfg)
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = sorted(f"{k}: file {tuple(state[k].shape)} != expected {expected[k]}"
                    for k in set(expected) & set(state) if tuple(state[k].shape) != expected[k])
    if missing or unexpected or shapes:
        raise CheckpointMismatchError(what, missing, unexpected, shapes)


# -- conventions ----------------------------------------------------------------------------------
def time_flip(dim: int, min_period: float = 4e-3, max_period: float = 4.0) -> torch.Tensor:
    """(dim, dim) float64 R with ``time_embedding(1 - tau) = R @ time_embedding(tau)`` (flow.py)."""
    half = dim // 2
    fraction = torch.linspace(0.0, 1.0, half, dtype=torch.float64)
    w = 2.0 * math.pi / (min_period * (max_period / min_period) ** fraction)
    cos, sin = torch.diag(w.cos()), torch.diag(w.sin())
    return torch.cat([torch.cat([-cos, sin], dim=1), torch.cat([sin, cos], dim=1)], dim=0)


def _pad(t: torch.Tensor, size: int, dim: int) -> torch.Tensor:
    """Zero-pad ``t`` along ``dim`` to ``size``."""
    shape = list(t.shape)
    shape[dim] = size - t.shape[dim]
    return torch.cat([t, t.new_zeros(shape)], dim=dim)


# -- the mapping ----------------------------------------------------------------------------------
def _vision(s: State, cfg: ModelConfig) -> State:
    out = {"image_encoder.vit.patch_embed.weight": s[VISION + "embeddings.patch_embedding.weight"],
           "image_encoder.vit.patch_embed.bias": s[VISION + "embeddings.patch_embedding.bias"],
           "image_encoder.pos_embed": s[VISION + "embeddings.position_embedding.weight"][None],
           "image_encoder.vit.norm.weight": s[VISION + "post_layernorm.weight"],
           "image_encoder.vit.norm.bias": s[VISION + "post_layernorm.bias"],
           "image_encoder.projector.weight": s[PROJECTOR + "weight"],
           "image_encoder.projector.bias": s[PROJECTOR + "bias"]}
    for i in range(cfg.vision.encoder.depth):
        src, dst = f"{VISION}encoder.layers.{i}.", f"image_encoder.vit.blocks.{i}."
        attn = src + "self_attn."
        for kind in ("weight", "bias"):
            out[dst + f"qkv.{kind}"] = torch.cat([s[f"{attn}{n}_proj.{kind}"] for n in "qkv"])
            out[dst + f"proj.{kind}"] = s[f"{attn}out_proj.{kind}"]
            for ours, theirs in (("norm1", "layer_norm1"), ("norm2", "layer_norm2"),
                                 ("fc1", "mlp.fc1"), ("fc2", "mlp.fc2")):
                out[dst + f"{ours}.{kind}"] = s[f"{src}{theirs}.{kind}"]
    return out


def _stream(s: State, src: str, dst: str, depth: int, adaptive: bool) -> State:
    """One Gemma stream's layers: q/k/v fused into ``qkv``, gate/up into ``gate_up``."""
    norm = ".dense." if adaptive else "."
    ours_norm = ".modulation." if adaptive else "."
    kinds = ("weight", "bias") if adaptive else ("weight",)
    out: State = {}
    for i in range(depth):
        a, b = f"{src}layers.{i}.", f"{dst}.{i}."
        out[b + "qkv.weight"] = torch.cat([s[f"{a}self_attn.{n}_proj.weight"] for n in "qkv"])
        out[b + "out.weight"] = s[a + "self_attn.o_proj.weight"]
        out[b + "gate_up.weight"] = torch.cat([s[a + "mlp.gate_proj.weight"], s[a + "mlp.up_proj.weight"]])
        out[b + "down.weight"] = s[a + "mlp.down_proj.weight"]
        for ours, theirs in (("attn_norm", "input_layernorm"), ("mlp_norm", "post_attention_layernorm")):
            for kind in kinds:
                out[f"{b}{ours}{ours_norm}{kind}"] = s[f"{a}{theirs}{norm}{kind}"]
    return out


def _action_and_time(s: State, cfg: ModelConfig) -> State:
    """Action projections padded to the contract width (velocity negated) and the time MLP with
    the ``1 - tau`` flip folded into its first layer."""
    n = cfg.action_dim
    w_in = s["time_mlp_in.weight"]
    flipped = (w_in.double() @ time_flip(cfg.expert.width).to(w_in.device)).to(w_in.dtype)
    return {"action_in.weight": _pad(s["action_in_proj.weight"], n, dim=1),
            "action_in.bias": s["action_in_proj.bias"],
            "action_out.weight": -_pad(s["action_out_proj.weight"], n, dim=0),
            "action_out.bias": -_pad(s["action_out_proj.bias"], n, dim=0),
            "time_mlp.0.weight": flipped, "time_mlp.0.bias": s["time_mlp_in.bias"],
            "time_mlp.2.weight": s["time_mlp_out.weight"], "time_mlp.2.bias": s["time_mlp_out.bias"]}


def convert_state(published: State, cfg: ModelConfig) -> State:
    """The VTLA tensors pi0.5 provides, under this model's names (everything but the tactile
    parts). Raises :class:`CheckpointMismatchError` naming each missing / mis-shaped tensor."""
    if cfg.action_dim < PI05_ACTION_DIM:
        raise ValueError(f"action_dim {cfg.action_dim} < pi0.5's {PI05_ACTION_DIM}")
    state = canonical_state(published)
    check_published(state, cfg)
    out = _vision(state, cfg)
    out["embed_tokens.weight"] = state[EMBEDDING]
    out |= _stream(state, VLM, "decoder.vlm", cfg.backbone.depth, adaptive=False)
    out |= _stream(state, EXPERT + "model.", "decoder.expert", cfg.expert.depth, adaptive=True)
    out["decoder.vlm_norm.weight"] = state[VLM + "norm.weight"]
    for kind in ("weight", "bias"):
        out[f"decoder.expert_norm.modulation.{kind}"] = state[f"{EXPERT}model.norm.dense.{kind}"]
    return out | _action_and_time(state, cfg)


def split_model_keys(model_state: dict, converted: State) -> tuple[list[str], list[str]]:
    """(keys pi0.5 fills, keys left to their initialisation); raises if a left key is not tactile
    or a converted key or shape is not the model's (the mapping and the model drifted apart)."""
    extra = sorted(set(converted) - set(model_state))
    shapes = sorted(f"{k}: converted {tuple(converted[k].shape)} != model {tuple(model_state[k].shape)}"
                    for k in set(converted) & set(model_state)
                    if tuple(converted[k].shape) != tuple(model_state[k].shape))
    left = sorted(set(model_state) - set(converted))
    untactile = [k for k in left if not k.startswith(TACTILE_PREFIXES)]
    if extra or shapes or untactile:
        raise CheckpointMismatchError("pi0.5 mapping", untactile, extra, shapes)
    return sorted(converted), left
