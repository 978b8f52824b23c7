"""Normalization statistics of the 64-dim state and action, saved with every checkpoint.

Quantile normalization (pi0.5): ``x_n = (x - c) / h`` with ``c = (q01 + q99) / 2`` and
``h = (q99 - q01) / 2``, so the 1 % and 99 % quantiles map to -1 and 1. ``h`` is floored at
1e-6 (openpi adds 1e-6 to the range likewise): a dim that (nearly) never varies in the data,
e.g. an arm that only held still in the demonstrations, keeps that tiny scale, so whatever the
model outputs there unnormalizes to (almost) no motion; the zero padding stays exactly zero.
(A floor of ``h = 1`` would turn a model error of 0.1 into 0.1 m or a broken quaternion.)
``mean_std`` mode uses mean and standard deviation instead, with the same floor.
Action statistics are per dim (64,) or per chunk step and dim (H, 64) (``data.action_stats:
per_step``): each step of a chunk scaled by its own spread.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from star_msgs_py.contract import STATE_DIM
from star_msgs_py.errors import ShapeError, require_finite

NORM_STATS_JSON = "norm_stats.json"
_MIN_RANGE = 1e-6


@dataclass(frozen=True)
class VectorStats:
    """Per-dim statistics of one 64-dim vector stream: arrays (64,), or (H, 64) per chunk step."""

    mean: np.ndarray
    std: np.ndarray
    q01: np.ndarray
    q99: np.ndarray

    @classmethod
    def from_data(cls, data: np.ndarray) -> "VectorStats":
        """Statistics of samples (..., 64) (e.g. every frame, or every action of every chunk)."""
        x = np.asarray(data, dtype=np.float64).reshape(-1, np.shape(data)[-1])
        if x.shape[1] != STATE_DIM or len(x) == 0:
            raise ShapeError(f"stats need samples of shape (..., {STATE_DIM}), got {np.shape(data)}")
        require_finite(x, "normalization data")
        q01, q99 = np.quantile(x, [0.01, 0.99], axis=0)
        return cls(x.mean(0), x.std(0), q01, q99)

    def _center_scale(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        if mode == "quantile":
            center, half = (self.q01 + self.q99) / 2, (self.q99 - self.q01) / 2
        elif mode == "mean_std":
            center, half = self.mean, self.std
        else:
            raise ValueError(f"normalization mode must be quantile or mean_std, got {mode!r}")
        return center, np.maximum(half, _MIN_RANGE)

    def normalize(self, x: np.ndarray, mode: str) -> np.ndarray:
        center, scale = self._center_scale(mode)
        return ((np.asarray(x, dtype=np.float64) - center) / scale).astype(np.float32)

    def unnormalize(self, x: np.ndarray, mode: str) -> np.ndarray:
        center, scale = self._center_scale(mode)
        return (np.asarray(x, dtype=np.float64) * scale + center).astype(np.float32)

    def to_dict(self) -> dict[str, list[float]]:
        return {k: np.asarray(getattr(self, k)).tolist() for k in ("mean", "std", "q01", "q99")}

    @classmethod
    def from_dict(cls, data: dict) -> "VectorStats":
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in ("mean", "std", "q01", "q99")}
        for key, value in arrays.items():
            if value.ndim not in (1, 2) or value.shape[-1] != STATE_DIM \
                    or value.shape != arrays["mean"].shape:
                raise ShapeError(f"norm stats {key} must have shape ({STATE_DIM},) or (H, "
                                 f"{STATE_DIM}) like the mean, got {value.shape}")
            require_finite(value, f"norm stats {key}")
        return cls(**arrays)


@dataclass(frozen=True)
class NormStats:
    """State and action statistics plus the normalization mode."""

    state: VectorStats
    action: VectorStats
    mode: str = "quantile"

    @classmethod
    def identity(cls) -> "NormStats":
        """Stats that leave vectors unchanged (mean_std with mean 0, std 1); for tests and demos."""
        zero, one = np.zeros(STATE_DIM), np.ones(STATE_DIM)
        unit = VectorStats(zero, one, -one, one)
        return cls(unit, unit, "mean_std")

    def save(self, directory: str | Path) -> None:
        data = {"mode": self.mode, "state": self.state.to_dict(), "action": self.action.to_dict()}
        (Path(directory) / NORM_STATS_JSON).write_text(json.dumps(data) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, directory: str | Path) -> "NormStats":
        data = json.loads((Path(directory) / NORM_STATS_JSON).read_text(encoding="utf-8"))
        return cls(VectorStats.from_dict(data["state"]), VectorStats.from_dict(data["action"]),
                   str(data["mode"]))
