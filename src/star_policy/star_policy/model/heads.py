"""Sparse future tactile prediction (paper Sec. IV-B): per-hand MLP heads on the backbone's
outputs of the tactile patch tokens (not the global token) predict, patch-wise, the normal-force
channel of the tactile image at future steps (T_S = {10, ..., 50}; DFTP: {1, ..., 5}). With the
sparse-tactile recipe the backbone holds only the activated patch tokens (inactive ones are
masked for every query, so the backbone drops them, as in sampling): those are the tokens that
predict; without it (w/o STTR) every patch does.

Targets are rendered from future taxel forces (B, 2, H, 268) with the taxel layout
(star_msgs_py.taxels): the normal-force channel (newtons / ``force_scale_n``) cut into the same
16x16 patches the encoder sees. The loss is the paper's (Sec. IV-B, L_future): the squared L2
error of each patch, i.e. summed over its 256 pixels, averaged over the predicting patches that
hold taxels (the others are zero by construction), the future steps, hands and batch. The paper
adds it to the flow loss unweighted (``recipe.future_tactile_weight`` 1.0). A mean over the pixels instead
would be 1/256 of it: with sparse contact its gradient on the backbone faded to 0.6 % of the
flow's within 150 ``tiny`` steps, so SFTP and "w/o SFTP" trained nearly the same model.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from star_msgs_py.taxels import TaxelLayout
from star_msgs_py.errors import ShapeError

from .config import ConfigError, ModelConfig
from .tactile import NUM_HANDS


class FutureTactileHeads(nn.Module):
    """(B, 2, P, D) patch-token outputs -> (B, 2, T, P, patch_pixels) predicted normal force."""

    def __init__(self, width: int, num_steps: int, patch_pixels: int):
        super().__init__()
        self.num_steps, self.patch_pixels = num_steps, patch_pixels
        self.heads = nn.ModuleList(
            nn.Sequential(nn.Linear(width, width), nn.GELU(approximate="tanh"),
                          nn.Linear(width, num_steps * patch_pixels))
            for _ in range(NUM_HANDS))

    def forward(self, patch_tokens: torch.Tensor) -> torch.Tensor:
        b, _, p, _ = patch_tokens.shape
        out = [head(patch_tokens[:, h]).view(b, p, self.num_steps, self.patch_pixels)
               for h, head in enumerate(self.heads)]
        return torch.stack(out, dim=1).transpose(2, 3)


class ForcePatchTargets(nn.Module):
    """Future forces (B, 2, T, 268) N -> normal-force patches (B, 2, T, P, patch_pixels), scaled."""

    def __init__(self, cfg: ModelConfig, layout: TaxelLayout):
        super().__init__()
        size, patch = cfg.tactile.image_size, cfg.tactile.encoder.patch_size
        if (layout.image_size, layout.patch_size) != (size, patch):
            raise ConfigError(f"taxel layout image/patch size {layout.image_size}/"
                              f"{layout.patch_size} != model tactile {size}/{patch}")
        self.num_taxels, self.force_scale = layout.num_taxels, cfg.tactile.force_scale_n
        pixel_taxel = np.full(size * size, layout.num_taxels, dtype=np.int64)  # index N = no taxel
        for taxel, pixels in enumerate(layout.taxel_pixels):
            pixel_taxel[pixels] = taxel
        g = size // patch
        by_patch = pixel_taxel.reshape(g, patch, g, patch).transpose(0, 2, 1, 3).reshape(g * g, -1)
        self.register_buffer("patch_pixel_taxel", torch.as_tensor(by_patch), persistent=False)
        has_taxel = np.zeros(g * g, dtype=bool)
        has_taxel[layout.patches_with_taxels] = True
        self.register_buffer("patch_has_taxel", torch.as_tensor(has_taxel), persistent=False)

    def forward(self, forces: torch.Tensor) -> torch.Tensor:
        if forces.shape[-1] != self.num_taxels or forces.shape[1] != NUM_HANDS:
            raise ShapeError(f"future tactile forces must be (B, 2, T, {self.num_taxels}), "
                             f"got {tuple(forces.shape)}")
        padded = torch.cat([forces.float(), forces.new_zeros(*forces.shape[:-1], 1).float()], -1)
        return padded[..., self.patch_pixel_taxel] / self.force_scale

    def loss(self, predicted: torch.Tensor, target: torch.Tensor,
             present: torch.Tensor | None = None, count: float | None = None) -> torch.Tensor:
        """Squared L2 error per patch (summed over its pixels), mean over the taxel patches whose
        token the backbone holds (``present`` (B, 2, P) bool; default all); 0 if there are none.
        ``count``: the number to divide by instead (a data-parallel batch's global mean)."""
        err = (predicted.float() - target).pow(2).sum(dim=-1)         # (B, 2, T, P)
        counted = self.patch_has_taxel.expand(*err.shape[:2], -1)
        if present is not None:
            counted = counted & present
        weight = counted[:, :, None, :].expand_as(err).to(err.dtype)
        return (err * weight).sum() / (weight.sum().clamp(min=1.0) if count is None else count)
