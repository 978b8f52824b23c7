"""The policy: one contract-level observation -> one 50 x 64 action chunk (what the node calls).

Actions come back unnormalized, as absolute targets in the action layout (star_msgs_py.vectors),
float32, with the 30 padding dims exactly zero; ``vectors.as_targets`` makes their quaternions
unit length for commanding.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from star_msgs_py.errors import ShapeError
from star_msgs_py.vectors import ACTIVE_MASK

from .checkpoint import Checkpoint, load_checkpoint
from .normalization import NormStats
from .preprocessing import ObservationBuilder, RawObservation
from .rtc import RTCGuide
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
                        dtype: torch.dtype | None = None, mask_tactile: bool = False
                        ) -> "VTLAPolicy":
        """``mask_tactile``: hide every tactile token when sampling, a policy trained with touch
        run without it (the paper's Tab. III "mask T")."""
        ckpt: Checkpoint = load_checkpoint(directory, device=device, dtype=dtype)
        if mask_tactile:
            cfg = ckpt.model.cfg
            if not cfg.recipe.use_tactile:
                raise ValueError(f"{directory}: the model has no tactile input to mask")
            ckpt.model.cfg = replace(cfg, recipe=replace(cfg.recipe, mask_tactile_at_inference=True))
        return cls(ckpt.model, ckpt.tokenizer, ckpt.norm_stats)

    def infer(self, images: Mapping[str, np.ndarray], tactile_images: np.ndarray | None,
              state: np.ndarray, instruction: str, *, seed: int | None = None,
              num_steps: int | None = None, rtc: ChunkGuide | None = None) -> np.ndarray:
        """(50, 64) float32 action chunk for one observation; bad inputs raise ValueError.
        ``rtc``: real-time chunking toward the executing chunk (:mod:`.rtc`)."""
        obs = self.builder([RawObservation(images, tactile_images, state, instruction)])
        guide = None if rtc is None else self._guide(rtc)
        normalized = self.model.sample_actions(obs.to(self.model.device), num_steps, seed=seed,
                                               rtc=guide)
        actions = self.norm_stats.action.unnormalize(normalized[0].cpu().numpy(),
                                                     self.norm_stats.mode)
        actions[:, ~ACTIVE_MASK] = 0.0
        if rtc is not None:             # exact, past the normalization round trip
            actions[:rtc.frozen_steps] = rtc.previous[:rtc.frozen_steps]
        return actions

    def _guide(self, rtc: ChunkGuide) -> RTCGuide:
        h = self.model.cfg.action_horizon
        previous = np.asarray(rtc.previous, dtype=np.float32)
        if previous.shape != (h, 64) or not np.isfinite(previous).all():
            raise ShapeError(f"RTC previous chunk must be finite ({h}, 64), got {previous.shape}")
        normalized = self.norm_stats.action.normalize(previous, self.norm_stats.mode)
        normalized[:, ~ACTIVE_MASK] = 0.0
        return RTCGuide(torch.from_numpy(normalized)[None].to(self.model.device),
                        rtc.frozen_steps, rtc.overlap_steps, rtc.max_guidance)


@dataclass(frozen=True)
class ChunkGuide:
    """Real-time chunking in the policy's action space: ``previous`` (H, 64) the executing
    chunk's targets for each new step, unnormalized (as :meth:`VTLAPolicy.infer` returns them); see :class:`.rtc.RTCGuide`."""

    previous: np.ndarray
    frozen_steps: int
    overlap_steps: int
    max_guidance: float = 5.0
