"""Print each preset's size: ``python -m star_policy.model.presets [tiny|cpu|paper] [--ablation NAME]``.

Models are instantiated on the meta device, so even ``paper`` (~3.5 B parameters) costs no memory.
"""
from __future__ import annotations

import argparse

import torch

from .config import PRESETS, ablation_names, load_config
from .vtla import VTLAModel


def parameter_counts(preset: str, ablation: str | None = None) -> dict[str, int]:
    """Parameters per top-level part of the model, and the total, built on the meta device."""
    cfg = load_config(preset, ablation=ablation)
    with torch.device("meta"):
        model = VTLAModel(cfg)
    counts = {name: sum(p.numel() for p in child.parameters())
              for name, child in model.named_children()}
    counts["total"] = model.num_parameters()
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("presets", nargs="*", metavar="PRESET", help=f"any of {list(PRESETS)} (default: all)")
    parser.add_argument("--ablation", choices=ablation_names())
    args = parser.parse_args(argv)
    for preset in args.presets or PRESETS:
        cfg = load_config(preset, ablation=args.ablation)
        counts = parameter_counts(preset, args.ablation)
        parts = ", ".join(f"{k} {v / 1e6:.1f}M" for k, v in counts.items() if k != "total" and v)
        print(f"{cfg.name}: {counts['total']:,} parameters ({parts}); {cfg.num_tokens} tokens "
              f"({cfg.num_prefix_tokens} prefix + {cfg.action_horizon} action)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
