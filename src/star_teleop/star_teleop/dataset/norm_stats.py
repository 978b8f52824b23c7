"""Normalization statistics of a dataset's state, action and action chunks.

Per dim: mean, std, min, max (exact, over every frame) and the 1st/99th percentiles (exact
up to ``RESERVOIR_ROWS`` rows, else estimated from a seeded uniform sample of that many rows).
``action_chunk`` is what a policy predicts: the absolute targets ``action[t:t+H]``
(star_msgs_py.vectors) for every frame t and the H = 50 steps that exist after it, pooled over
the steps (every frame but the last H-1 counted H times); ``action_chunk_per_step`` the same per
chunk step k (each value an (H, 64) list; training ``data.action_stats: per_step``).
"""
from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from star_msgs_py.contract import ACTION_HORIZON, STATE_DIM

RESERVOIR_ROWS = 200_000
NORM_STATS_FORMAT = "star-norm-stats"
NORM_STATS_VERSION = 3    # 2: hand joint targets absolute; 3: EE targets absolute too


class StatsAccumulator:
    """Running per-dim statistics of (N, D) row batches."""

    def __init__(self, dim: int = STATE_DIM, *, seed: int = 0,
                 reservoir_rows: int = RESERVOIR_ROWS) -> None:
        self.count, self.reservoir_rows = 0, reservoir_rows
        self._sum = np.zeros(dim)
        self._sum_sq = np.zeros(dim)
        self._min = np.full(dim, np.inf)
        self._max = np.full(dim, -np.inf)
        self._sample = np.empty((0, dim), dtype=np.float32)
        self._rng = np.random.default_rng(seed)

    def add(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, dtype=np.float64).reshape(-1, self._sum.size)
        if not len(rows):
            return
        self._sum += rows.sum(0)
        self._sum_sq += np.square(rows).sum(0)
        self._min = np.minimum(self._min, rows.min(0))
        self._max = np.maximum(self._max, rows.max(0))
        room = self.reservoir_rows - len(self._sample)
        if room > 0:
            self._sample = np.concatenate([self._sample, rows[:room].astype(np.float32)])
        rest = rows[max(room, 0):]
        if len(rest):  # reservoir sampling (Algorithm R), one draw per row
            seen = self.count + max(room, 0) + np.arange(1, len(rest) + 1)
            slots = (self._rng.random(len(rest)) * seen).astype(np.int64)
            keep = slots < self.reservoir_rows
            self._sample[slots[keep]] = rest[keep].astype(np.float32)
        self.count += len(rows)

    def result(self) -> dict[str, list[float] | int]:
        if self.count == 0:
            raise ValueError("no rows to compute statistics of")
        mean = self._sum / self.count
        std = np.sqrt(np.maximum(self._sum_sq / self.count - mean ** 2, 0.0))
        q01, q99 = np.quantile(self._sample.astype(np.float64), [0.01, 0.99], axis=0)
        return {"count": int(self.count), "mean": mean.tolist(), "std": std.tolist(),
                "min": self._min.tolist(), "max": self._max.tolist(),
                "q01": q01.tolist(), "q99": q99.tolist()}


def action_chunks(action: np.ndarray, horizon: int = ACTION_HORIZON) -> list[np.ndarray]:
    """``action[t:t+horizon]`` for every frame t: (<= horizon, 64) each."""
    return [action[t:t + horizon] for t in range(len(action))]


def compute_norm_stats(episodes: Iterable[tuple[np.ndarray, np.ndarray]],
                       horizon: int = ACTION_HORIZON) -> dict:
    """Statistics over ``(state (T, 64), action (T, 64))`` pairs, one per episode."""
    state, action, chunk = StatsAccumulator(seed=0), StatsAccumulator(seed=1), \
        StatsAccumulator(seed=2)
    per_step = [StatsAccumulator(seed=3 + k, reservoir_rows=RESERVOIR_ROWS // horizon)
                for k in range(horizon)]
    episodes_seen = 0
    for s, a in episodes:
        state.add(s)
        action.add(a)
        chunks = action_chunks(a, horizon)
        if chunks:
            chunk.add(np.concatenate(chunks))
        for k, accumulator in enumerate(per_step):
            accumulator.add(np.array([c[k] for c in chunks if len(c) > k]).reshape(-1, STATE_DIM))
        episodes_seen += 1
    steps: list[dict] = []
    for accumulator in per_step:   # a step no episode reaches: the chunk repeats the one before
        steps.append(accumulator.result() if accumulator.count or not steps else steps[-1])
    return {"format": NORM_STATS_FORMAT, "version": NORM_STATS_VERSION, "episodes": episodes_seen,
            "horizon": horizon, "state": state.result(), "action": action.result(),
            "action_chunk": chunk.result(),
            "action_chunk_per_step": {key: [step[key] for step in steps] for key in steps[0]}}


def write_norm_stats(path: Path, stats: dict) -> Path:
    path.write_text(json.dumps(stats, indent=1) + "\n", encoding="utf-8")
    return path


def load_norm_stats(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """``{"state"|"action"|"action_chunk": {"mean": (64,), ...}}`` as float32 arrays."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    return {group: {k: np.asarray(v, dtype=np.float32) for k, v in doc[group].items()
                    if k != "count"} for group in ("state", "action", "action_chunk")}
