"""Real-time chunking guidance (Black et al., 2025, "Real-Time Execution of Action Chunking Flow
Policies"): a new chunk denoised as an inpainting of the one still executing.

While a chunk is computed, the robot keeps executing the previous one: the first ``d`` steps of
the new chunk (d = the inference delay in control steps) will have been executed from the old
chunk by the time the new one arrives, so they are **frozen** to the old chunk's actions; the
following steps, up to ``H - s`` (s: steps executed per chunk), are pulled toward the old chunk
with weights fading to zero (the paper's eq. 5), the rest is free. At each Euler step at time
tau (0 noise, 1 data, as in :mod:`.flow`) with velocity v, the final chunk is estimated as
``A1 = A + (1 - tau) v`` and the velocity is corrected by the pseudo-inverse guidance

    v += min(beta, (1 - tau) / (tau r2)) * J^T (W * (Y - A1)),   r2 = (1 - tau)^2 / (tau^2 + (1 - tau)^2)

(J = dA1/dA: one vector-Jacobian product through the action expert per step; beta = 5, the
paper's). The frozen steps are then set to Y exactly. Without a guide, or with all weights zero,
sampling is plain sampling, bit for bit.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from star_msgs_py.errors import ShapeError


def guidance_weights(horizon: int, frozen_steps: int, overlap_steps: int) -> torch.Tensor:
    """(H,) float32: 1 for the ``frozen_steps`` first, then ``c (e^c - 1) / (e - 1)`` with
    ``c = (overlap - i) / (overlap - frozen + 1)`` up to ``overlap_steps``, 0 after (eq. 5)."""
    if not 0 <= frozen_steps <= overlap_steps <= horizon:
        raise ValueError(f"need 0 <= frozen_steps <= overlap_steps <= horizon, got "
                         f"{frozen_steps}, {overlap_steps}, {horizon}")
    i = torch.arange(horizon, dtype=torch.float64)
    c = (overlap_steps - i) / (overlap_steps - frozen_steps + 1)
    w = c * torch.expm1(c) / math.expm1(1.0)
    w = torch.where(i < frozen_steps, torch.ones_like(w), w)
    return torch.where(i >= overlap_steps, torch.zeros_like(w), w).float()


@dataclass(frozen=True)
class RTCGuide:
    """What a new chunk is guided toward: ``previous`` (B, H, 64) normalized, the old chunk's
    action for each step of the new chunk (rows past its end are ignored: give overlap_steps at
    most its remaining length), ``frozen_steps`` d, ``overlap_steps`` H - s, ``max_guidance`` beta."""

    previous: torch.Tensor
    frozen_steps: int
    overlap_steps: int
    max_guidance: float = 5.0

    def weights(self, horizon: int) -> torch.Tensor:
        return guidance_weights(horizon, self.frozen_steps, self.overlap_steps)


def guided_euler(velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], x: torch.Tensor,
                 times: list[torch.Tensor], dt: float, guide: RTCGuide,
                 action_mask: torch.Tensor) -> torch.Tensor:
    """Forward Euler from noise ``x`` with RTC guidance; ``velocity(x, tau)`` is the model's."""
    if tuple(guide.previous.shape) != tuple(x.shape):
        raise ShapeError(f"RTC previous chunk must have shape {tuple(x.shape)}, "
                         f"got {tuple(guide.previous.shape)}")
    target = guide.previous.to(device=x.device, dtype=torch.float32) * action_mask
    w = guide.weights(x.shape[1]).to(x.device)[None, :, None] * action_mask
    if not bool(w.any()):
        for tau in times:
            x = x + dt * velocity(x, tau)
        return x
    for tau in times:
        t = float(tau[0])
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            v = velocity(xg, tau)
            estimate = xg + (1.0 - t) * v
            (pull,) = torch.autograd.grad(estimate, xg, grad_outputs=w * (target - estimate))
        r2 = (1.0 - t) ** 2 / (t ** 2 + (1.0 - t) ** 2)
        scale = guide.max_guidance if t == 0.0 else min(guide.max_guidance, (1.0 - t) / (t * r2))
        x = x.detach() + dt * (v.detach() + scale * pull * action_mask)
    d = guide.frozen_steps
    x = x.clone()
    x[:, :d] = target[:, :d]
    return x
