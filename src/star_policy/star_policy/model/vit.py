"""Pre-LayerNorm ViT blocks shared by the image and the tactile encoders (SigLIP / MAE style)."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .config import ViTConfig


class ViTBlock(nn.Module):
    """LayerNorm -> multi-head self-attention -> residual; LayerNorm -> GELU MLP -> residual."""

    def __init__(self, width: int, mlp_dim: int, num_heads: int):
        super().__init__()
        self.num_heads = num_heads
        self.norm1 = nn.LayerNorm(width, eps=1e-6)
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.norm2 = nn.LayerNorm(width, eps=1e-6)
        self.fc1 = nn.Linear(width, mlp_dim)
        self.fc2 = nn.Linear(mlp_dim, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        qkv = self.qkv(self.norm1(x)).view(b, n, 3, self.num_heads, d // self.num_heads)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)
        attn = F.scaled_dot_product_attention(q, k, v)
        x = x + self.proj(attn.transpose(1, 2).reshape(b, n, d))
        return x + self.fc2(F.gelu(self.fc1(self.norm2(x)), approximate="tanh"))


def conv_stem(in_channels: int, width: int, patch_size: int) -> nn.Sequential:
    """log2(patch_size) stride-2 3x3 convolutions (GroupNorm + GELU between), channels doubling up
    to ``width``: the same (H/p, W/p) token grid as a p x p patch embedding."""
    steps = patch_size.bit_length() - 1
    channels = [in_channels] + [max(16, width >> (steps - 1 - i)) for i in range(steps - 1)] + [width]
    layers: list[nn.Module] = []
    for i in range(steps):
        layers.append(nn.Conv2d(channels[i], channels[i + 1], 3, stride=2, padding=1))
        if i < steps - 1:
            layers += [nn.GroupNorm(1, channels[i + 1]), nn.GELU(approximate="tanh")]
    return nn.Sequential(*layers)


class ViTEncoder(nn.Module):
    """Patch embedding (one strided convolution, or a convolutional stem) plus ``depth`` blocks
    and a final LayerNorm; positions are added by the caller."""

    def __init__(self, cfg: ViTConfig, in_channels: int = 3):
        super().__init__()
        if cfg.stem == "conv":
            self.patch_embed = conv_stem(in_channels, cfg.width, cfg.patch_size)
        else:
            self.patch_embed = nn.Conv2d(in_channels, cfg.width, cfg.patch_size,
                                         stride=cfg.patch_size)
        self.blocks = nn.ModuleList(ViTBlock(cfg.width, cfg.mlp_dim, cfg.num_heads)
                                    for _ in range(cfg.depth))
        self.norm = nn.LayerNorm(cfg.width, eps=1e-6)

    def patchify(self, images: torch.Tensor) -> torch.Tensor:
        """(N, C, H, W) -> (N, tokens, width), row-major over the patch grid."""
        return self.patch_embed(images).flatten(2).transpose(1, 2)

    def encode(self, tokens: torch.Tensor) -> torch.Tensor:
        for block in self.blocks:
            tokens = block(tokens)
        return self.norm(tokens)


def sincos_2d(grid: int, width: int) -> torch.Tensor:
    """Fixed 2D sine-cosine position embedding (grid*grid, width), as MAE / VTP use (row-major)."""
    quarter = width // 4
    omega = 1.0 / (10000 ** (torch.arange(quarter, dtype=torch.float64) / quarter))
    coords = torch.arange(grid, dtype=torch.float64)
    rows, cols = torch.meshgrid(coords, coords, indexing="ij")

    def embed(pos: torch.Tensor) -> torch.Tensor:
        angles = pos.reshape(-1, 1) * omega[None]
        return torch.cat([angles.sin(), angles.cos()], dim=1)

    return torch.cat([embed(rows), embed(cols)], dim=1).float()

