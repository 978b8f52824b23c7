"""An exponential moving average of the model's weights, as openpi keeps one (``ema_decay`` 0.99).

After every optimizer step ``ema = decay * ema + (1 - decay) * weights``, starting from the
weights at step 0. Checkpoints store it next to the trained weights (``ema.safetensors``) and
inference loads it when present (model.checkpoint): the average of the last ~1/(1 - decay)
steps is smoother than the last step's weights. Buffers are not averaged; the EMA's state dict
takes them from the model.
"""
from __future__ import annotations

import torch
from torch import nn


class WeightEMA:
    """The averaged parameters of one model (fp32, on the model's device)."""

    def __init__(self, model: nn.Module, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must lie in (0, 1), got {decay}")
        self.decay = decay
        self.shadow = {n: p.detach().float().clone() for n, p in model.named_parameters()}

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        for name, p in model.named_parameters():
            self.shadow[name].lerp_(p.detach().float(), 1.0 - self.decay)

    def state_dict(self, model: nn.Module) -> dict[str, torch.Tensor]:
        """The model's state dict with the averaged parameters (in the model's dtypes)."""
        state = model.state_dict()
        return {k: self.shadow[k].to(v.dtype) if k in self.shadow else v for k, v in state.items()}

    def load(self, state: dict[str, torch.Tensor]) -> None:
        """Restore the average from an EMA state dict (a checkpoint's ``ema.safetensors``)."""
        for name in self.shadow:
            self.shadow[name].copy_(state[name].float())
