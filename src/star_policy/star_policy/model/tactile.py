"""Tactile encoder: ViT over each hand's 224x224x3 tactile image -> 196 patch tokens plus one
learnable global token per hand (prepended, like a CLS token), MLP-projected to the backbone width.

The same encoder serves both hands (paper Sec. IV-B); only the global tokens are per hand. The
encoder sees the whole tactile image, so the global token summarises the full tactile field; the
contact gate acts later, in the backbone's attention mask. Its patch embedding, blocks and final
norm are what visual-tactile pretraining (VTP) produces: :func:`load_vtp_weights` initialises
them from a safetensors file, and :func:`save_vtp_weights` writes one.
"""
from __future__ import annotations

from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from .config import TactileConfig
from .errors import require_matching_state
from .vit import ViTEncoder, sincos_2d

FORCE_CHANNEL = 2  # normal force in newtons (star_msgs_py.taxels)
NUM_HANDS = 2


class TactileEncoder(nn.Module):
    """(B, 2, 224, 224, 3) tactile images -> global (B, 2, D) or None, patches (B, 2, 196, D)."""

    def __init__(self, cfg: TactileConfig, out_width: int, *, global_token: bool):
        super().__init__()
        self.cfg = cfg
        width = cfg.encoder.width
        self.vit = ViTEncoder(cfg.encoder)
        grid = cfg.image_size // cfg.encoder.patch_size
        self.register_buffer("pos_embed", sincos_2d(grid, width)[None], persistent=False)
        self.register_buffer("channel_scale", channel_scale(cfg), persistent=False)
        self.global_tokens = (nn.Parameter(torch.randn(NUM_HANDS, width) * 0.02)
                              if global_token else None)
        hidden = cfg.projector_hidden or out_width
        self.projector = nn.Sequential(nn.Linear(width, hidden), nn.GELU(approximate="tanh"),
                                       nn.Linear(hidden, out_width))

    def forward(self, tactile: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        b = tactile.shape[0]
        dtype = next(self.vit.parameters()).dtype
        images = to_pixels(tactile.flatten(0, 1), self.channel_scale).to(dtype)
        tokens = self.vit.patchify(images) + self.pos_embed.to(dtype)
        if self.global_tokens is not None:
            hands = self.global_tokens[None].expand(b, -1, -1).reshape(b * NUM_HANDS, 1, -1)
            tokens = torch.cat([hands, tokens], dim=1)
        out = self.projector(self.vit.encode(tokens)).reshape(b, NUM_HANDS, tokens.shape[1], -1)
        if self.global_tokens is None:
            return None, out
        return out[:, :, 0], out[:, :, 1:]

    def vtp_state_dict(self) -> dict[str, torch.Tensor]:
        """The weights VTP pretrains: the ViT (patch embedding, blocks, final norm)."""
        return vtp_state_dict(self.vit)


def channel_scale(cfg: TactileConfig) -> torch.Tensor:
    """(3,) per-channel input scale: presence and contact as they are, force / ``force_scale_n``."""
    scale = torch.ones(3)
    scale[FORCE_CHANNEL] = 1.0 / cfg.force_scale_n
    return scale


def to_pixels(tactile: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(N, H, W, 3) tactile images -> (N, 3, H, W) encoder input, channels scaled."""
    return (tactile * scale).permute(0, 3, 1, 2)


def vtp_state_dict(vit: ViTEncoder) -> dict[str, torch.Tensor]:
    """A tactile ViT's weights under the key names of a VTP checkpoint file."""
    return {f"vit.{k}": v for k, v in vit.state_dict().items()}


def save_vtp_weights(vit: ViTEncoder, path: str | Path) -> None:
    """Write a (VTP-pretrained) tactile ViT to a safetensors file that :func:`load_vtp_weights` reads."""
    tensors = {k: v.detach().to("cpu").contiguous() for k, v in vtp_state_dict(vit).items()}
    save_file(tensors, str(path), metadata={"format": "star-vtp-tactile-encoder"})


def load_vtp_weights(encoder: TactileEncoder, path: str | Path) -> None:
    """Initialise the encoder's ViT from a VTP safetensors file; any key or shape mismatch raises."""
    if not Path(path).is_file():
        raise FileNotFoundError(
            f"VTP checkpoint {path} not found (tactile.vtp_checkpoint): pretrain it with "
            f"`star-train --stage vtp` (its <output>/tactile_encoder.safetensors), give another "
            f"with --vtp-checkpoint, or train without VTP (ablation wo_vtp)")
    loaded = load_file(str(path))
    require_matching_state(f"VTP checkpoint {path}", encoder.vtp_state_dict(), loaded)
    encoder.vit.load_state_dict({k[len("vit."):]: v for k, v in loaded.items()})
