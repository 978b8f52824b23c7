"""The policy: one contract-level observation -> one 50 x 64 action chunk (what the node calls).

Actions come back unnormalized, in the dataset's action representation (relative to the
current state, star_msgs_py.vectors), float32, with the 30 padding dims exactly zero;
``vectors.to_absolute`` turns them into commands.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from star_msgs_py.vectors import ACTIVE_MASK

from .checkpoint import Checkpoint, load_checkpoint
from .normalization import NormStats
from .preprocessing import ObservationBuilder, RawObservation
from .tokenizer import Tokenizer
from .vtla import VTLAModel


class VTLAPolicy:
    """Preprocessing + cached flow sampling + unnormalization around a :class:`VTLAModel`."""

    def __init__(self, model: VTLAModel, tokenizer: Tokenizer, norm_stats: NormStats):
        self.model = model.eval()
        self.norm_stats = norm_stats
        self.builder = ObservationBuilder(model.cfg, tokenizer, norm_stats)

    @classmethod
    def from_checkpoint(cls, directory: str | Path, *, device: torch.device | str = "cpu",
                        dtype: torch.dtype | None = None) -> "VTLAPolicy":
        ckpt: Checkpoint = load_checkpoint(directory, device=device, dtype=dtype)
        return cls(ckpt.model, ckpt.tokenizer, ckpt.norm_stats)

    def infer(self, images: Mapping[str, np.ndarray], tactile_images: np.ndarray | None,
              state: np.ndarray, instruction: str, *, seed: int | None = None,
              num_steps: int | None = None) -> np.ndarray:
        """(50, 64) float32 action chunk for one observation; bad inputs raise ValueError."""
        obs = self.builder([RawObservation(images, tactile_images, state, instruction)])
        normalized = self.model.sample_actions(obs.to(self.model.device), num_steps, seed=seed)
        actions = self.norm_stats.action.unnormalize(normalized[0].cpu().numpy(),
                                                     self.norm_stats.mode)
        actions[:, ~ACTIVE_MASK] = 0.0
        return actions
