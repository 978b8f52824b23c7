"""A PNG bar chart of the paper's SR and TCR per task (matplotlib, headless Agg backend)."""
from __future__ import annotations

from pathlib import Path


def write_chart(per_task: dict[str, dict], path: str | Path, title: str = "") -> Path:
    """Grouped bars of ``success_rate`` and ``task_completion_rate`` for each task of
    ``per_task`` (task -> ``metrics.summarize`` report), trial counts under the names."""
    import matplotlib

    matplotlib.use("Agg")            # no display: render straight to the file
    import matplotlib.pyplot as plt

    tasks = list(per_task)
    x = range(len(tasks))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.8 * len(tasks) + 1.5), 3.6), dpi=120)
    for offset, key, label in ((-0.2, "success_rate", "SR"), (0.2, "task_completion_rate", "TCR")):
        values = [per_task[t][key] for t in tasks]
        bars = ax.bar([i + offset for i in x], values, width=0.38, label=label)
        ax.bar_label(bars, labels=[f"{v:.2f}" for v in values], fontsize=8, padding=2)
    ax.set_xticks(list(x), [f"{t}\n({per_task[t]['episodes']} trials)" for t in tasks], fontsize=8)
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("rate")
    ax.set_title(title or "closed-loop evaluation", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
