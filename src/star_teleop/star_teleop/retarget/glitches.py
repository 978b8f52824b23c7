"""Glitch rejection at the retargeting input: a tracked fingertip that jumps is held until the
jump is confirmed.

Real hand tracking streams jump: about one frame in eleven lies more than 20 mm from its
neighbours (up to 85 mm), and a solver that follows such a frame swings the joints by more
than 0.5 rad for one frame. Per fingertip, a position more than ``max_jump_m`` from the last
accepted one is held (the last accepted position and rotation are used instead) unless the
previous frame already jumped to about the same place: a real fast move is then taken one
frame late, a one-frame outlier never. After ``max_held_frames`` held frames in a row the
input is taken as it is (the tracker has moved on; holding longer would freeze the finger).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GlitchConfig:
    """``config/teleop.yaml`` section ``retarget.glitches``."""

    enabled: bool = True
    max_jump_m: float = 0.02     # per frame (60 Hz: 1.2 m/s), from the last accepted position
    max_held_frames: int = 3

    def __post_init__(self) -> None:
        if not self.max_jump_m > 0 or self.max_held_frames < 1:
            raise ValueError("glitches.max_jump_m must be > 0 and max_held_frames >= 1")


class GlitchFilter:
    """Stateful per-fingertip outlier rejection; :meth:`filter` once per frame."""

    def __init__(self, config: GlitchConfig = GlitchConfig()):
        self.config = config
        self.held_frames = 0                      # frames with at least one fingertip held
        self.largest_held_jump_m = 0.0            # in the last frame
        self.reset()

    def reset(self) -> None:
        """Forget the history (the next frame is accepted as it is)."""
        self._positions: np.ndarray | None = None
        self._rotations: np.ndarray | None = None
        self._candidate: np.ndarray | None = None
        self._held = None

    def filter(self, positions: np.ndarray, rotations: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Positions (n, 3) [and rotations (n, 3, 3)] to use, and which fingertips were held."""
        held = np.zeros(len(positions), dtype=bool)
        self.largest_held_jump_m = 0.0
        if not self.config.enabled or self._positions is None:
            self._accept(positions, rotations, ~held)
            self._candidate, self._held = positions.copy(), np.zeros(len(positions), dtype=int)
            return positions, rotations, held
        cfg = self.config
        jump = np.linalg.norm(positions - self._positions, axis=1)
        confirmed = np.linalg.norm(positions - self._candidate, axis=1) <= cfg.max_jump_m
        held = (jump > cfg.max_jump_m) & ~confirmed & (self._held < cfg.max_held_frames)
        self._candidate = positions.copy()
        self._held = np.where(held, self._held + 1, 0)
        self._accept(positions, rotations, ~held)
        if held.any():
            self.held_frames += 1
            self.largest_held_jump_m = float(jump[held].max())
        out_rotations = None
        if rotations is not None:
            out_rotations = self._rotations.copy() if self._rotations is not None else rotations
        return self._positions.copy(), out_rotations, held

    def _accept(self, positions: np.ndarray, rotations: np.ndarray | None,
                take: np.ndarray) -> None:
        if self._positions is None:
            self._positions = positions.copy()
        else:
            self._positions[take] = positions[take]
        if rotations is not None:
            if self._rotations is None:
                self._rotations = rotations.copy()
            else:
                self._rotations[take] = rotations[take]
