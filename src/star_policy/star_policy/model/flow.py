"""Flow matching (paper Problem Statement; pi0): time sampling, interpolation and time embedding.

Convention: tau = 0 is pure noise, tau = 1 the data.

* interpolation ``a_tau = (1 - tau) * eps + tau * a``, target velocity ``v = a - eps``;
* time sampling, the shifted Beta of pi0: ``tau = s * (1 - x)`` with ``x ~ Beta(alpha, beta)``
  (defaults alpha = 1.5, beta = 1, s = 0.999), i.e. ``p(tau) = Beta((s - tau) / s; alpha, beta)``.
  It puts more weight on noisy times (small tau) and never samples tau > s;
* inference: forward Euler from tau = 0 to 1 in ``num_steps`` steps of ``1 / num_steps``.

openpi writes time the other way round (``t = 1 - tau``, 1 = noise, target ``eps - a``); weights
ported from a pi0.5 checkpoint must see ``1 - tau`` in their time embedding.
"""
from __future__ import annotations

import math

import torch

from .config import FlowConfig


def sample_time(batch_size: int, cfg: FlowConfig, device: torch.device | str = "cpu") -> torch.Tensor:
    """(B,) float32 flow times from the shifted Beta above (torch's global RNG)."""
    beta = torch.distributions.Beta(torch.tensor(cfg.beta_alpha), torch.tensor(cfg.beta_beta))
    x = beta.sample((batch_size,)).to(device=device, dtype=torch.float32)
    return cfg.time_scale * (1.0 - x)


def interpolate(actions: torch.Tensor, noise: torch.Tensor, tau: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """(noisy actions a_tau, target velocity a - eps) for times ``tau`` (B,)."""
    t = tau[:, None, None]
    return (1.0 - t) * noise + t * actions, actions - noise


def time_embedding(tau: torch.Tensor, dim: int, min_period: float = 4e-3,
                   max_period: float = 4.0) -> torch.Tensor:
    """Sine-cosine embedding (B, dim) of scalar times, with periods from ``min_period`` to ``max_period``."""
    fraction = torch.linspace(0.0, 1.0, dim // 2, dtype=torch.float64, device=tau.device)
    period = min_period * (max_period / min_period) ** fraction
    angles = tau.double()[:, None] * (2.0 * math.pi / period)[None]
    return torch.cat([angles.sin(), angles.cos()], dim=1).float()
