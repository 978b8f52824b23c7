"""Each loss's share of the gradient on the parameters the losses share.

The flow loss and the future tactile (SFTP) loss both reach the VLM backbone and the tactile
encoder; whether SFTP shapes them is a question of how large its gradient there is next to the
flow's. On a measured step the backward pass runs in two parts, the flow term first (graph kept)
and the weighted SFTP term after it: the gradients add up to the total's (up to float rounding),
and the flow term's gradient is read between the two. Unmeasured steps run one backward.

Metrics per group g (``backbone``: ``decoder.vlm``; ``tactile_encoder``):
``grad/<g>/flow`` and ``grad/<g>/future_tactile`` are L2 norms of each term's gradient (the
SFTP one including its recipe weight), ``grad/<g>/future_tactile_to_flow`` their ratio.
"""
from __future__ import annotations

import torch
from torch import nn

GROUPS = {"backbone": "decoder.vlm.", "tactile_encoder": "tactile_encoder."}


class LossGradients:
    """Backward of ``flow + weight * future_tactile``, optionally measuring each term's gradient."""

    def __init__(self, model: nn.Module, weight: float):
        self.weight = weight
        named = list(model.named_parameters())
        self.groups = {g: [p for n, p in named if n.startswith(prefix) and p.requires_grad]
                       for g, prefix in GROUPS.items()}
        self.groups = {g: ps for g, ps in self.groups.items() if ps}

    def backward(self, losses: dict[str, torch.Tensor], measure: bool) -> dict[str, float]:
        """Accumulate the total loss's gradient; with ``measure``, return the metrics above."""
        if not measure or "future_tactile" not in losses:
            losses["loss"].backward()
            return {}
        losses["flow"].backward(retain_graph=True)
        flow = {g: _norm([p.grad for p in ps]) for g, ps in self.groups.items()}
        before = {g: [_grad(p).clone() for p in ps] for g, ps in self.groups.items()}
        (self.weight * losses["future_tactile"]).backward()
        out = {}
        for g, ps in self.groups.items():
            tactile = _norm([_grad(p) - b for p, b in zip(ps, before[g])])
            out |= {f"grad/{g}/flow": flow[g], f"grad/{g}/future_tactile": tactile,
                    f"grad/{g}/future_tactile_to_flow": tactile / max(flow[g], 1e-30)}
        return out


def _grad(p: torch.Tensor) -> torch.Tensor:
    return p.grad if p.grad is not None else torch.zeros_like(p)


def _norm(grads: list[torch.Tensor | None]) -> float:
    total = sum(float(g.detach().float().pow(2).sum()) for g in grads if g is not None)
    return total ** 0.5
