"""SigLIP-style image encoder: ViT with learned positions, linearly projected to the backbone width."""
from __future__ import annotations

import torch
from torch import nn

from .config import VisionConfig
from .vit import ViTEncoder


class ImageEncoder(nn.Module):
    """(B, V, 3, H, W) images in [-1, 1] -> (B, V * tokens_per_view, backbone width) tokens."""

    def __init__(self, cfg: VisionConfig, out_width: int):
        super().__init__()
        self.cfg = cfg
        self.vit = ViTEncoder(cfg.encoder)
        self.pos_embed = nn.Parameter(torch.randn(1, cfg.tokens_per_view, cfg.encoder.width) * 0.02)
        self.projector = nn.Linear(cfg.encoder.width, out_width)   # PaliGemma's multi-modal projector

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        b, v = images.shape[:2]
        tokens = self.vit.patchify(images.flatten(0, 1).to(self.pos_embed.dtype)) + self.pos_embed
        return self.projector(self.vit.encode(tokens)).reshape(b, v * self.cfg.tokens_per_view, -1)
