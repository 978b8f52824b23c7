"""Gemma-style decoder with two weight sets sharing attention per layer (pi0 / pi0.5 design).

Prefix tokens (images, tactile, language) run through the VLM backbone's weights, action tokens
through the action expert's weights; in every layer both streams' queries, keys and values are
concatenated and attend jointly under one mask. Layers: RMSNorm, RoPE, multi-query / grouped
attention, GELU-gated MLP. The action expert's norms are adaptive (pi0.5's adaRMS): the flow
time embedding gives each norm a scale, a shift and a residual gate, zero-initialised.

Cached inference: ``forward(prefix, None, ..., return_cache=True)`` returns each layer's prefix
keys/values (after RoPE); ``forward(None, suffix, ..., cache=cache)`` then runs only the action
tokens against them. The cache is read, never written or grown.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .config import GemmaConfig

KVCache = list[tuple[torch.Tensor, torch.Tensor]]   # per layer: keys, values (B, kv_heads, Np, hd)


class RMSNorm(nn.Module):
    """Gemma RMSNorm ``x / rms(x) * (1 + w)``; with ``cond_dim`` it is adaptive:
    ``x / rms(x) * (1 + scale(c)) + shift(c)`` and also returns a residual gate ``gate(c)``."""

    def __init__(self, width: int, cond_dim: int | None = None, eps: float = 1e-6):
        super().__init__()
        self.eps = eps
        if cond_dim is None:
            self.weight = nn.Parameter(torch.zeros(width))
            self.modulation = None
        else:
            self.weight = None
            self.modulation = nn.Linear(cond_dim, 3 * width)
            nn.init.zeros_(self.modulation.weight)
            nn.init.zeros_(self.modulation.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        xf = x.float()
        normed = xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + self.eps)
        if self.modulation is None:
            return (normed * (1.0 + self.weight.float())).to(x.dtype), None
        scale, shift, gate = self.modulation(cond).float()[:, None].chunk(3, dim=-1)
        return (normed * (1.0 + scale) + shift).to(x.dtype), gate.to(x.dtype)


def _residual(x: torch.Tensor, y: torch.Tensor, gate: torch.Tensor | None) -> torch.Tensor:
    return x + y if gate is None else x + y * gate


class DecoderLayer(nn.Module):
    """One stream's weights of one layer: attention projections and the gated MLP."""

    def __init__(self, cfg: GemmaConfig, cond_dim: int | None):
        super().__init__()
        self.cfg = cfg
        self.attn_norm = RMSNorm(cfg.width, cond_dim)
        self.qkv = nn.Linear(cfg.width, (cfg.num_heads + 2 * cfg.num_kv_heads) * cfg.head_dim,
                             bias=False)
        self.out = nn.Linear(cfg.num_heads * cfg.head_dim, cfg.width, bias=False)
        self.mlp_norm = RMSNorm(cfg.width, cond_dim)
        self.gate_up = nn.Linear(cfg.width, 2 * cfg.mlp_dim, bias=False)
        self.down = nn.Linear(cfg.mlp_dim, cfg.width, bias=False)

    def project(self, x: torch.Tensor, cond: torch.Tensor | None):
        """Normed input -> q (B, H, N, hd), k, v (B, KV, N, hd) before RoPE, and the residual gate."""
        c = self.cfg
        h, gate = self.attn_norm(x, cond)
        b, n = x.shape[:2]
        qkv = self.qkv(h).view(b, n, c.num_heads + 2 * c.num_kv_heads, c.head_dim).transpose(1, 2)
        q, k, v = qkv.split([c.num_heads, c.num_kv_heads, c.num_kv_heads], dim=1)
        return q, k, v, gate

    def finish(self, x: torch.Tensor, attended: torch.Tensor, gate: torch.Tensor | None,
               cond: torch.Tensor | None) -> torch.Tensor:
        """Output projection + residual, then the MLP block + residual."""
        b, _, n, _ = attended.shape
        x = _residual(x, self.out(attended.transpose(1, 2).reshape(b, n, -1)), gate)
        h, gate = self.mlp_norm(x, cond)
        g, u = self.gate_up(h).chunk(2, dim=-1)
        return _residual(x, self.down(F.gelu(g, approximate="tanh") * u), gate)


@dataclass
class AttentionMask:
    """Additive attention bias (B, 1, Q, K): 0 where a query may attend, -inf elsewhere.

    Rows without any allowed key would make softmax NaN; they are opened to every key for the
    softmax and their attention output is then set to zero (``empty_rows``), so such a token
    only keeps its residual stream. The bias is built once per forward and shared by all layers.
    """

    bias: torch.Tensor
    empty_rows: torch.Tensor | None

    @classmethod
    def build(cls, allowed: torch.Tensor, dtype: torch.dtype = torch.float32) -> "AttentionMask":
        """From a boolean (B, Q, K) mask, True = may attend."""
        empty = ~allowed.any(dim=-1)
        has_empty = bool(empty.any())
        if has_empty:
            allowed = allowed | empty[..., None]
        bias = torch.zeros(allowed.shape, dtype=dtype, device=allowed.device)
        bias.masked_fill_(~allowed, float("-inf"))
        return cls(bias[:, None], empty if has_empty else None)


def rope_tables(positions: torch.Tensor, head_dim: int, base: float = 10_000.0):
    """cos, sin tables (B, 1, N, head_dim / 2) for integer positions (B, N)."""
    half = head_dim // 2
    inv_freq = base ** (-torch.arange(half, dtype=torch.float32, device=positions.device) / half)
    angles = positions.float()[:, None, :, None] * inv_freq
    return angles.cos(), angles.sin()


def apply_rope(x: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    x1, x2 = x.float().chunk(2, dim=-1)
    return torch.cat([x1 * cos - x2 * sin, x2 * cos + x1 * sin], dim=-1).to(x.dtype)


def attend(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: AttentionMask) -> torch.Tensor:
    out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask.bias,
                                         enable_gqa=q.shape[1] != k.shape[1])
    if mask.empty_rows is not None:
        out = out.masked_fill(mask.empty_rows[:, None, :, None], 0.0)
    return out


class MixtureDecoder(nn.Module):
    """The VLM backbone and the action expert, layer by layer, with shared attention."""

    def __init__(self, backbone: GemmaConfig, expert: GemmaConfig):
        super().__init__()
        self.head_dim = backbone.head_dim
        self.vlm = nn.ModuleList(DecoderLayer(backbone, None) for _ in range(backbone.depth))
        self.expert = nn.ModuleList(DecoderLayer(expert, expert.width) for _ in range(expert.depth))
        self.vlm_norm = RMSNorm(backbone.width)
        self.expert_norm = RMSNorm(expert.width, expert.width)

    def forward(self, prefix: torch.Tensor | None, suffix: torch.Tensor | None,
                mask: AttentionMask, positions: torch.Tensor, cond: torch.Tensor | None = None,
                *, cache: KVCache | None = None, return_cache: bool = False):
        """Run the streams; ``positions`` cover the new tokens (prefix then suffix).

        Returns (prefix_out | None, suffix_out | None, cache | None). With ``cache`` the prefix
        must be None: its keys/values come from the cache.
        """
        if cache is not None and prefix is not None:
            raise ValueError("give either prefix tokens or a prefix cache, not both")
        cos, sin = rope_tables(positions, self.head_dim)
        n_prefix = 0 if prefix is None else prefix.shape[1]
        new_cache: KVCache = []
        for i in range(len(self.vlm)):
            streams = []
            if prefix is not None:
                streams.append((prefix, self.vlm[i], None))
            if suffix is not None:
                streams.append((suffix, self.expert[i], cond))
            parts = [layer.project(x, c) for x, layer, c in streams]
            q = apply_rope(torch.cat([p[0] for p in parts], dim=2), cos, sin)
            k = apply_rope(torch.cat([p[1] for p in parts], dim=2), cos, sin)
            v = torch.cat([p[2] for p in parts], dim=2)
            if return_cache:
                new_cache.append((k[:, :, :n_prefix], v[:, :, :n_prefix]))
            if cache is not None:
                k = torch.cat([cache[i][0], k], dim=2)
                v = torch.cat([cache[i][1], v], dim=2)
            attended = attend(q, k, v, mask)
            sizes = [x.shape[1] for x, _, _ in streams]
            outs = [layer.finish(x, a, p[3], c) for (x, layer, c), a, p
                    in zip(streams, attended.split(sizes, dim=2), parts)]
            if prefix is not None:
                prefix = outs.pop(0)
            if suffix is not None:
                suffix = outs.pop(0)
        prefix_out = None if prefix is None else self.vlm_norm(prefix)[0]
        suffix_out = None if suffix is None else self.expert_norm(suffix, cond)[0]
        return prefix_out, suffix_out, (new_cache if return_cache else None)
