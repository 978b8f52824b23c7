"""Seeded per-episode variation of a scripted demonstration: the spread a human operator gives
(timing, approach offsets, grasp points within what still succeeds), so a policy does not see
one path per scene. ``scale`` 0 gives the nominal plan; the draws come from the episode's own
generator, so the same (seed, variation seed) always gives the same demonstration."""
from __future__ import annotations

import numpy as np


class Variation:
    """Draws scaled by ``scale`` (config/experts/variation.yaml ``scale``; 1 = as configured)."""

    def __init__(self, rng: np.random.Generator, scale: float = 1.0):
        self.rng, self.scale = rng, float(scale)

    def duration(self, seconds: float, spread: float = 0.15) -> float:
        """``seconds`` stretched or shortened by up to ``spread`` (fraction)."""
        return float(seconds * (1.0 + self.scale * spread * self.rng.uniform(-1.0, 1.0)))

    def offset(self, size_m, dims: int = 3) -> np.ndarray:
        """A uniform offset in [-size, size] per axis (``size_m`` scalar or per axis)."""
        size = np.broadcast_to(np.asarray(size_m, dtype=float), (dims,))
        return self.scale * size * self.rng.uniform(-1.0, 1.0, dims)

    def value(self, nominal: float, spread: float) -> float:
        """``nominal`` plus or minus up to ``spread``."""
        return float(nominal + self.scale * spread * self.rng.uniform(-1.0, 1.0))
