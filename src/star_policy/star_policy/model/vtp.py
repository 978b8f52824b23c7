"""Visual-tactile joint pretraining (VTP, paper Sec. IV-B and appendix; after M2VTP / MAE).

Pairs of (wrist image, tactile image) of the same hand, both 224x224 cut into the same 16x16
patches (196 tokens each), with fixed 2D sine-cosine positions. Each modality independently
hides 75 % of its patches; the visible ones go through modality-specific ViT encoders, get a
learnable modality embedding, and pass a shared fusion encoder; modality-specific decoders
(MAE-style: mask tokens, positions, blocks) reconstruct every patch. The loss is the MSE on the
masked patches against per-patch normalized targets ``(x - mean) / std``, averaged per modality
and summed over the two.

The tactile branch is exactly the policy's tactile ViT (same config, same input scaling and
positions), so :meth:`VTPModel.save_tactile_encoder` writes the file that
``tactile.vtp_checkpoint`` points to.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.paths import config_path

from .config import ConfigError, TactileConfig, ViTConfig, read_yaml, load_config
from .tactile import channel_scale, save_vtp_weights, to_pixels
from .vit import ViTBlock, ViTEncoder, sincos_2d

MODALITIES = ("image", "tactile")


@dataclass(frozen=True)
class VTPConfig:
    """VTP sizes; both modality encoders use ``tactile.encoder`` (the policy's tactile ViT)."""

    tactile: TactileConfig
    fusion_depth: int
    decoder_width: int
    decoder_depth: int
    decoder_mlp_dim: int
    decoder_heads: int
    mask_ratio: float = 0.75

    @property
    def num_patches(self) -> int:
        return self.tactile.patches_per_hand

    @property
    def num_visible(self) -> int:
        return max(1, round(self.num_patches * (1.0 - self.mask_ratio)))


def load_vtp_config(preset: str, **model_overrides) -> VTPConfig:
    """VTP sizes for a policy preset (config/model/vtp.yaml), tied to that preset's tactile encoder."""
    table = read_yaml(config_path("model", "vtp.yaml"))
    if preset not in table:
        raise ConfigError(f"no VTP sizes for preset {preset!r} in vtp.yaml; have {sorted(table)}")
    tactile = load_config(preset, overrides=model_overrides or None).tactile
    try:
        cfg = VTPConfig(tactile=tactile, **table[preset])
    except TypeError as exc:
        raise ConfigError(f"vtp.yaml[{preset}]: {exc}") from exc
    if not 0.0 < cfg.mask_ratio < 1.0:
        raise ConfigError(f"vtp mask_ratio must lie in (0, 1), got {cfg.mask_ratio}")
    return cfg


class _Decoder(nn.Module):
    """MAE decoder: project, insert mask tokens, add positions, blocks, predict patch pixels."""

    def __init__(self, cfg: VTPConfig, in_width: int, patch_pixels: int):
        super().__init__()
        grid = cfg.tactile.image_size // cfg.tactile.encoder.patch_size
        self.embed = nn.Linear(in_width, cfg.decoder_width)
        self.mask_token = nn.Parameter(torch.randn(1, 1, cfg.decoder_width) * 0.02)
        self.register_buffer("pos_embed", sincos_2d(grid, cfg.decoder_width)[None], persistent=False)
        self.blocks = nn.ModuleList(ViTBlock(cfg.decoder_width, cfg.decoder_mlp_dim, cfg.decoder_heads)
                                    for _ in range(cfg.decoder_depth))
        self.norm = nn.LayerNorm(cfg.decoder_width, eps=1e-6)
        self.head = nn.Linear(cfg.decoder_width, patch_pixels)

    def forward(self, visible: torch.Tensor, restore: torch.Tensor) -> torch.Tensor:
        b, n_visible, _ = visible.shape
        x = self.embed(visible)
        hidden = self.mask_token.expand(b, restore.shape[1] - n_visible, -1)
        x = torch.cat([x, hidden], dim=1)
        x = torch.gather(x, 1, restore[..., None].expand(-1, -1, x.shape[-1])) + self.pos_embed
        for block in self.blocks:
            x = block(x)
        return self.head(self.norm(x))


class VTPModel(nn.Module):
    """MAE-style joint masked reconstruction of wrist and tactile images."""

    def __init__(self, cfg: VTPConfig):
        super().__init__()
        self.cfg = cfg
        vit: ViTConfig = cfg.tactile.encoder
        self.patch = vit.patch_size
        grid = cfg.tactile.image_size // self.patch
        self.encoders = nn.ModuleDict({m: ViTEncoder(vit) for m in MODALITIES})
        self.register_buffer("pos_embed", sincos_2d(grid, vit.width)[None], persistent=False)
        self.register_buffer("tactile_scale", channel_scale(cfg.tactile), persistent=False)
        self.modality_embed = nn.ParameterDict(
            {m: nn.Parameter(torch.randn(1, 1, vit.width) * 0.02) for m in MODALITIES})
        self.fusion = nn.ModuleList(ViTBlock(vit.width, vit.mlp_dim, vit.num_heads)
                                    for _ in range(cfg.fusion_depth))
        self.fusion_norm = nn.LayerNorm(vit.width, eps=1e-6)
        pixels = 3 * self.patch ** 2
        self.decoders = nn.ModuleDict({m: _Decoder(cfg, vit.width, pixels) for m in MODALITIES})

    def _inputs(self, wrist_images: torch.Tensor, tactile_images: torch.Tensor) -> dict[str, torch.Tensor]:
        size = self.cfg.tactile.image_size
        b = wrist_images.shape[0]
        if tuple(wrist_images.shape) != (b, 3, size, size):
            raise ShapeError(f"wrist_images must be (B, 3, {size}, {size}) in [-1, 1], got "
                             f"{tuple(wrist_images.shape)}")
        if tuple(tactile_images.shape) != (b, size, size, 3):
            raise ShapeError(f"tactile_images must be (B, {size}, {size}, 3), got "
                             f"{tuple(tactile_images.shape)}")
        for name, value in (("wrist_images", wrist_images), ("tactile_images", tactile_images)):
            if not bool(torch.isfinite(value).all()):
                raise NonFiniteError(f"{name} hold NaN or inf")
        return {"image": wrist_images.float(),
                "tactile": to_pixels(tactile_images.float(), self.tactile_scale)}

    def patches(self, pixels: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) -> (B, 196, 3 * p * p), row-major patches, channel-last inside a patch."""
        b, c, h, w = pixels.shape
        p = self.patch
        x = pixels.reshape(b, c, h // p, p, w // p, p).permute(0, 2, 4, 3, 5, 1)
        return x.reshape(b, (h // p) * (w // p), p * p * c)

    def random_masking(self, batch: int, generator: torch.Generator | None = None
                       ) -> tuple[torch.Tensor, torch.Tensor]:
        """(keep, restore) indices: ``keep`` (B, visible) random patches; ``restore`` undoes the shuffle."""
        n = self.cfg.num_patches
        noise = torch.rand(batch, n, generator=generator, device=self.pos_embed.device)
        shuffle = torch.argsort(noise, dim=1)
        return shuffle[:, :self.cfg.num_visible], torch.argsort(shuffle, dim=1)

    def compute_loss(self, wrist_images: torch.Tensor, tactile_images: torch.Tensor, *,
                     generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """wrist_images (B, 3, 224, 224) in [-1, 1]; tactile_images (B, 224, 224, 3) (star_msgs_py).

        Returns ``{"loss", "image", "tactile"}``; masks are drawn independently per modality.
        """
        pixels = self._inputs(wrist_images, tactile_images)
        b = wrist_images.shape[0]
        visible, masks, restores = [], {}, {}
        for m in MODALITIES:
            tokens = self.encoders[m].patchify(pixels[m]) + self.pos_embed
            keep, restore = self.random_masking(b, generator)
            kept = torch.gather(tokens, 1, keep[..., None].expand(-1, -1, tokens.shape[-1]))
            visible.append(self.encoders[m].encode(kept) + self.modality_embed[m])
            mask = torch.ones(b, self.cfg.num_patches, device=tokens.device)
            mask[:, :keep.shape[1]] = 0.0
            masks[m], restores[m] = torch.gather(mask, 1, restore), restore   # 1 = hidden
        fused = torch.cat(visible, dim=1)
        for block in self.fusion:
            fused = block(fused)
        fused = self.fusion_norm(fused).split([v.shape[1] for v in visible], dim=1)
        out = {}
        for m, tokens in zip(MODALITIES, fused):
            predicted = self.decoders[m](tokens, restores[m])
            target = normalized_patches(self.patches(pixels[m]))
            per_patch = (predicted - target).pow(2).mean(dim=-1)
            out[m] = (per_patch * masks[m]).sum() / masks[m].sum()
        out["loss"] = out["image"] + out["tactile"]
        return out

    def save_tactile_encoder(self, path: str | Path) -> None:
        """Write the pretrained tactile ViT for the policy's ``tactile.vtp_checkpoint``."""
        save_vtp_weights(self.encoders["tactile"], path)


def normalized_patches(patches: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Per-patch normalized targets ``(x - mean) / sqrt(var + eps)`` (MAE's norm_pix_loss)."""
    mean = patches.mean(dim=-1, keepdim=True)
    var = patches.var(dim=-1, keepdim=True, unbiased=False)
    return (patches - mean) / (var + eps).sqrt()
