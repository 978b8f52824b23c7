"""The loss curves of a training run as a PNG, drawn from its ``metrics.jsonl`` at the end of a run.

One panel with the total, flow and future tactile (SFTP) losses against the step (log scale,
as losses span decades), one with the SFTP-to-flow gradient ratio on the VLM backbone when the
run logged it (grad_share.py). A resumed run's file holds all its segments, so the curve covers
the whole run. matplotlib's headless Agg backend: no display needed.
"""
from __future__ import annotations

import json
from pathlib import Path

LOSS_CURVE_FILE = "loss_curve.png"
LOSSES = ("loss", "flow", "future_tactile", "image", "tactile")
RATIO = "grad/backbone/future_tactile_to_flow"


def plot_loss_curves(metrics_path: str | Path, png_path: str | Path) -> bool:
    """Draw ``png_path`` from the records of ``metrics_path``; False when there are none."""
    path = Path(metrics_path)
    records = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()
               if line.strip()] if path.is_file() else []
    if not records:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ratio = [r for r in records if RATIO in r]
    fig, axes = plt.subplots(1, 2 if ratio else 1, figsize=(11 if ratio else 6, 4), squeeze=False)
    ax = axes[0, 0]
    for key in LOSSES:
        points = [(r["step"], r[key]) for r in records if key in r and r[key] > 0]
        if points:
            ax.plot(*zip(*points), label=key)
    ax.set(xlabel="step", ylabel="loss", yscale="log", title="training losses")
    ax.grid(True, alpha=0.3)
    ax.legend()
    if ratio:
        ax = axes[0, 1]
        ax.plot([r["step"] for r in ratio], [r[RATIO] for r in ratio])
        ax.set(xlabel="step", ylabel="|grad SFTP| / |grad flow|", yscale="log",
               title="SFTP gradient on the VLM backbone")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
    return True
