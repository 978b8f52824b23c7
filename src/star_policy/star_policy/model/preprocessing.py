"""Contract-level observations (camera images, tactile images, state, instruction) -> model inputs.

Camera images (uint8 HxWx3 RGB at native resolution) are resized to the model's square input
keeping their aspect ratio and padded with black (as openpi's ``resize_with_pad``), then scaled to
[-1, 1]. Tactile images come from ``star_msgs_py.taxels`` and the contact gate is read off them
with ``TaxelLayout.gate_from_image``. The state is normalized with the checkpoint's statistics
and written into the prompt as 256 bins.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from star_msgs_py.contract import STATE_DIM
from star_msgs_py.errors import NonFiniteError, ShapeError
from star_msgs_py.taxels import TaxelLayout, default_layout
from star_msgs_py.vectors import check_vector

from .config import ModelConfig
from .normalization import NormStats
from .tokenizer import PromptEncoder, Tokenizer
from .vtla import Observation


@dataclass
class RawObservation:
    """One time step as the robot gives it.

    images: camera name -> uint8 (H, W, 3) RGB; tactile_images: (2, 224, 224, 3) float32
    (left, right; ``TaxelLayout.tactile_image``); state: (64,) float32 in the layout of
    star_msgs_py.vectors; instruction: the language instruction.
    """

    images: Mapping[str, np.ndarray]
    tactile_images: np.ndarray | None
    state: np.ndarray
    instruction: str


def resize_with_pad(image: np.ndarray, size: int) -> torch.Tensor:
    """uint8 (H, W, 3) -> float32 (3, size, size) in [-1, 1], aspect kept, black padding."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ShapeError(f"camera image must be uint8 (H, W, 3), got {img.dtype} {img.shape}")
    h, w = img.shape[:2]
    scale = size / max(h, w)
    nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
    x = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1)[None].float()
    x = F.interpolate(x, size=(nh, nw), mode="bilinear", antialias=True, align_corners=False)
    x = x.clamp(0, 255) / 127.5 - 1.0
    top, left = (size - nh) // 2, (size - nw) // 2
    return F.pad(x, (left, size - nw - left, top, size - nh - top), value=-1.0)[0]


class ObservationBuilder:
    """Turns :class:`RawObservation` samples into a batched :class:`Observation`."""

    def __init__(self, cfg: ModelConfig, tokenizer: Tokenizer, norm_stats: NormStats,
                 layout: TaxelLayout | None = None):
        self.cfg, self.norm_stats = cfg, norm_stats
        self.layout = layout or default_layout()
        self.prompt = PromptEncoder(tokenizer, cfg.max_token_len, cfg.state_bins)

    def __call__(self, samples: Sequence[RawObservation]) -> Observation:
        c = self.cfg
        images, tactile, gates, tokens, masks = [], [], [], [], []
        for sample in samples:
            missing = [name for name in c.vision.cameras if name not in sample.images]
            if missing:
                raise ShapeError(f"missing camera images {missing}; the model takes "
                                 f"{list(c.vision.cameras)}")
            images.append(torch.stack([resize_with_pad(sample.images[name], c.vision.image_size)
                                       for name in c.vision.cameras]))
            if c.recipe.use_tactile:
                t = np.asarray(sample.tactile_images, dtype=np.float32) \
                    if sample.tactile_images is not None else None
                size = c.tactile.image_size
                if t is None or t.shape != (2, size, size, 3):
                    got = None if t is None else t.shape
                    raise ShapeError(f"tactile_images must have shape (2, {size}, {size}, 3), got {got}")
                if not np.isfinite(t).all():
                    raise NonFiniteError("tactile_images hold NaN or inf")
                tactile.append(torch.from_numpy(t))
                gates.append(torch.from_numpy(self.layout.gate_from_image(t)))
            state = check_vector(np.asarray(sample.state, dtype=np.float32), what="state")
            if state.shape != (STATE_DIM,):
                raise ShapeError(f"state must have shape ({STATE_DIM},), got {state.shape}")
            ids, mask = self.prompt(sample.instruction, self.norm_stats.state.normalize(
                state, self.norm_stats.mode))
            tokens.append(torch.from_numpy(ids))
            masks.append(torch.from_numpy(mask))
        b = len(images)
        return Observation(
            images=torch.stack(images),
            image_mask=torch.ones(b, len(c.vision.cameras), dtype=torch.bool),
            tokens=torch.stack(tokens), token_mask=torch.stack(masks),
            tactile=torch.stack(tactile) if tactile else None,
            tactile_gate=torch.stack(gates) if gates else None)
