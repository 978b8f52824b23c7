"""Training-time image augmentation as openpi applies it (``openpi.models.model.preprocess_observation``).

Camera images that are not wrist views get a random crop of 95 % of each side resized back to
full size, then a random rotation in [-5, 5] degrees (corners outside the image are black);
every view then gets colour jitter: brightness, contrast and saturation factors drawn uniformly
in [0.7, 1.3], [0.6, 1.4] and [0.5, 1.5] (torchvision's ``ColorJitter(0.3, 0.4, 0.5)``
semantics), applied in that order. Crop, resize and rotation are one affine resampling
(bilinear), so the image is interpolated once.

Every draw comes from the generator the caller passes; the trainer seeds it with (seed, step),
so an augmented step is the same in any run, resumed or not. Tactile images are never
augmented: their pixels are taxels at fixed places.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F


class ImageAugmenter:
    """(B, V, 3, S, S) images in [-1, 1] -> augmented images, same shape and range."""

    def __init__(self, cameras: Sequence[str], *, crop: float = 0.95, rotate_deg: float = 5.0,
                 brightness: float = 0.3, contrast: float = 0.4, saturation: float = 0.5):
        self.geometric = torch.tensor(["wrist" not in name for name in cameras])   # (V,)
        self.crop, self.rotate = crop, math.radians(rotate_deg)
        self.jitter = (brightness, contrast, saturation)

    def __call__(self, images: torch.Tensor, generator: torch.Generator, *, first: int = 0,
                 total: int | None = None) -> torch.Tensor:
        """Augment samples ``first .. first + B - 1`` of a batch of ``total`` (default B): the
        draws are made for the whole batch, so a data-parallel rank's slice gets the draws a
        single process gives those samples."""
        b, v = images.shape[:2]
        total = b if total is None else total
        draws = torch.rand(total, v, 6, generator=generator)[first:first + b].flatten(0, 1)
        x = (images.float().flatten(0, 1) + 1.0) / 2.0                       # (N, 3, S, S) in [0, 1]
        geometric = self.geometric.repeat(b)
        if geometric.any():
            x[geometric] = self._crop_rotate(x[geometric], draws[geometric, :3])
        x = self._color(x, draws[:, 3:])
        return (x * 2.0 - 1.0).reshape(images.shape).to(images.dtype)

    def _crop_rotate(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """A random 95 % crop, resized to full size, rotated by a random angle about its centre;
        ``u`` (N, 3) uniform draws: crop centre x, y and angle."""
        shift = (1.0 - self.crop) * (2.0 * u[:, :2] - 1.0)                  # crop centre, in [-1, 1] units
        angle = self.rotate * (2.0 * u[:, 2] - 1.0)
        cos, sin = torch.cos(angle) * self.crop, torch.sin(angle) * self.crop
        theta = torch.stack([torch.stack([cos, -sin, shift[:, 0]], -1),
                             torch.stack([sin, cos, shift[:, 1]], -1)], 1)   # output -> input
        grid = F.affine_grid(theta.to(x.device), list(x.shape), align_corners=False)
        return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)

    def _color(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Brightness, contrast, saturation from ``u`` (N, 3) uniform draws."""
        spread = torch.tensor(self.jitter)
        factors = (1.0 + spread * (2.0 * u - 1.0)).to(x.device)
        brightness, contrast, saturation = (factors[:, k, None, None, None] for k in range(3))
        x = (x * brightness).clamp(0.0, 1.0)
        mean = _gray(x).mean(dim=(-3, -2, -1), keepdim=True)
        x = (mean + contrast * (x - mean)).clamp(0.0, 1.0)
        gray = _gray(x)
        return (gray + saturation * (x - gray)).clamp(0.0, 1.0)


def _gray(x: torch.Tensor) -> torch.Tensor:
    """(N, 3, H, W) RGB -> (N, 1, H, W) luma (ITU-R 601, as torchvision)."""
    r, g, b = x.unbind(dim=1)
    return (0.299 * r + 0.587 * g + 0.114 * b)[:, None]
