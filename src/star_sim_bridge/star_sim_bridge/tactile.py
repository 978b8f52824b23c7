"""Piezoresistive taxel model on top of MuJoCo's touch sensors.

MuJoCo's touch sensor on each taxel site gives the normal contact force (N) on that taxel's
skin geom. A real piezoresistive taxel adds noise, reads nothing below a dead zone and
saturates: ``reading = clip(force + noise, 0, saturation)``, then readings below the dead zone
are 0. With the dead zone several noise deviations wide, no contact reads exactly zero.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py.taxels import SensorModel


class TaxelSensor:
    """Turns true normal forces into sensor readings; seeded, so episodes repeat exactly."""

    def __init__(self, model: SensorModel, *, noise: bool = True, seed: int = 0):
        self.model = model
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    def reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def read(self, forces: np.ndarray) -> np.ndarray:
        """Sensor readings (float32, N) for true forces of any shape."""
        f = np.asarray(forces, dtype=np.float64)
        if self.noise and self.model.noise_std_n > 0:
            f = f + self.rng.normal(0.0, self.model.noise_std_n, f.shape)
        f = np.clip(f, 0.0, self.model.saturation_n)
        f[f < self.model.dead_zone_n] = 0.0
        return f.astype(np.float32)
