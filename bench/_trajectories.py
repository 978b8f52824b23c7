"""Closed-loop trials against the demonstrations, frame by frame: where a trained policy's
episode leaves the expert's. Reads exported episodes (30 Hz HDF5, star-export) of both; a trial
recorded by ``star-eval --mcap`` is exported first.

For each side: the EE height (mm), the thumb-index pinch closure (mean of the thumb and index
MCP joints, rad: what every task's grasp closes; the other fingers mostly hold a pre-shape) and
the summed tactile force (N) over time, drawn as one chart (demonstrations grey, trials
coloured), and the events a reader checks first: when a hand first touched (summed force above
``TOUCH_N``) and when it first lifted ``LIFT_MM`` above its height at that touch.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RATE_HZ = 30.0
TOUCH_N = 1.0       # summed pad force that counts as touching
LIFT_MM = 5.0       # above the height at first touch: lifted


@dataclass
class Trace:
    """One episode's per-frame signals, per side (arrays of the episode's length)."""
    name: str
    z_mm: dict[str, np.ndarray]
    closure: dict[str, np.ndarray]
    force_n: dict[str, np.ndarray]

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(next(iter(self.z_mm.values())))) / RATE_HZ

    def touch_s(self, side: str) -> float | None:
        hit = np.flatnonzero(self.force_n[side] > TOUCH_N)
        return float(hit[0] / RATE_HZ) if hit.size else None

    def lift_s(self, side: str) -> float | None:
        """First time after the first touch the EE is ``LIFT_MM`` above its height there."""
        touch = self.touch_s(side)
        if touch is None:
            return None
        k = int(round(touch * RATE_HZ))
        up = np.flatnonzero(self.z_mm[side][k:] > self.z_mm[side][k] + LIFT_MM)
        return float((k + up[0]) / RATE_HZ) if up.size else None


def read_trace(path: Path, name: str | None = None) -> Trace:
    """The signals of one exported episode (``episodes/*.h5``)."""
    from star_msgs_py.contract import SIDES, hand_joint_names
    from star_msgs_py.vectors import EE_SLICES, HAND_SLICES
    from star_teleop.dataset import layout
    from star_teleop.dataset.reader import open_episode

    with open_episode(path) as h5:
        state = h5[layout.STATE][:]
        forces = {s: h5[layout.tactile_force_key(s)][:].sum(axis=1) for s in SIDES}
    pinch = {s: [HAND_SLICES[s].start + hand_joint_names(s).index(f"{s}_{j}_mcp")
                 for j in ("thumb", "index")] for s in SIDES}
    return Trace(name or Path(path).stem,
                 {s: state[:, EE_SLICES[s].start + 2] * 1000.0 for s in SIDES},
                 {s: state[:, pinch[s]].mean(axis=1) for s in SIDES}, forces)


def export_trials(mcap_dir: Path, out: Path) -> list[Path]:
    """Export every trial MCAP under ``mcap_dir`` (star-eval --mcap) to ``out``; the episodes."""
    from star_teleop.dataset.export import export_episode
    from star_teleop.dataset.settings import ExportSettings

    settings = ExportSettings.from_file()
    for mcap in sorted(Path(mcap_dir).rglob("*.mcap")):
        export_episode(mcap, out, settings, progress=False)
    return sorted((out / "episodes").glob("*.h5"))


def active_sides(traces: Sequence[Trace]) -> list[str]:
    """The sides whose hand touched something in any demonstration."""
    return [s for s in ("left", "right") if any(t.touch_s(s) is not None for t in traces)]


def event_rows(demos: Sequence[Trace], trials: Sequence[Trace]) -> list[list[object]]:
    """Table rows: episode, side, first touch (s), lift after it (s), peak force (N)."""
    rows = []
    for kind, traces in (("demonstration", demos), ("trial", trials)):
        for trace in traces:
            for side in active_sides(demos):
                touch, lift = trace.touch_s(side), trace.lift_s(side)
                rows.append([f"{kind} {trace.name}", side,
                             "-" if touch is None else f"{touch:.2f}",
                             "-" if lift is None else f"{lift:.2f}",
                             f"{trace.force_n[side].max():.1f}"])
    return rows


def chart(demos: Sequence[Trace], trials: Sequence[Trace], png: Path, title: str) -> Path:
    """EE height, hand closure and touch over time for the active sides; one PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sides = active_sides(demos) or ["right"]
    signals = [("EE height (mm)", "z_mm"), ("pinch closure (rad)", "closure"),
               ("summed pad force (N)", "force_n")]
    fig, axes = plt.subplots(len(signals), len(sides), figsize=(6 * len(sides), 7),
                             sharex=True, squeeze=False)
    for col, side in enumerate(sides):
        for row, (label, attr) in enumerate(signals):
            ax = axes[row][col]
            for k, trace in enumerate(demos):
                ax.plot(trace.t, getattr(trace, attr)[side], color="0.6", lw=1,
                        label="demonstrations" if k == 0 else None)
            for trace in trials:
                ax.plot(trace.t, getattr(trace, attr)[side], lw=1.5, label=trace.name)
            ax.set_ylabel(f"{side}: {label}")
            ax.grid(alpha=0.3)
        axes[-1][col].set_xlabel("time in episode (s)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    plt.close(fig)
    return png
