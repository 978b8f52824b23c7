"""Glitch rejection at the retargeting input: a tracked fingertip that jumps is held for a frame,
and then followed at a bounded speed, never in one leap.

Real hand tracking streams jump: on the shipped MediaPipe recording (``config/motions``) about
one frame in eleven has a fingertip more than 20 mm from the frame before (up to 85 mm), and
those jumps are not one-frame spikes that come back: they come in runs of 2-3 frames during
fast moves, where the tracker's estimate lurches. Per fingertip, an input more than
``max_jump_m`` from the last accepted position is held (the last accepted position and
rotation are used) unless the frame before already jumped to about the same place or the
fingertip was held ``max_held_frames`` frames in a row; a jump that is not held is limited: the
fingertip moves ``max_jump_m`` towards the input this frame, and on in the next frames until
it has caught up. A one-frame outlier never reaches the solver; a real fast move arrives a
few frames late. (Holding and then taking the input whole, as before, moved the solver in one
leap after every run of jumps and made the joints jump more on the recording, not less.)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GlitchConfig:
    """``config/teleop.yaml`` section ``retarget.glitches``."""

    enabled: bool = True
    max_jump_m: float = 0.02     # per frame (60 Hz: 1.2 m/s), from the last accepted position
    max_held_frames: int = 1

    def __post_init__(self) -> None:
        if not self.max_jump_m > 0 or self.max_held_frames < 1:
            raise ValueError("glitches.max_jump_m must be > 0 and max_held_frames >= 1")


class GlitchFilter:
    """Stateful per-fingertip outlier rejection; :meth:`filter` once per frame."""

    def __init__(self, config: GlitchConfig = GlitchConfig()):
        self.config = config
        self.jump_frames = 0                      # frames with at least one fingertip held or limited
        self.largest_jump_m = 0.0                 # in the last frame, of those fingertips
        self.reset()

    def reset(self) -> None:
        """Forget the history (the next frame is accepted as it is)."""
        self._positions: np.ndarray | None = None
        self._rotations: np.ndarray | None = None
        self._candidate: np.ndarray | None = None
        self._held = None

    def filter(self, positions: np.ndarray, rotations: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Positions (n, 3) [and rotations (n, 3, 3)] to use, and which fingertips were not taken
        as they came (held or limited)."""
        self.largest_jump_m = 0.0
        if not self.config.enabled or self._positions is None:
            self._positions, self._candidate = positions.copy(), positions.copy()
            self._rotations = None if rotations is None else rotations.copy()
            self._held = np.zeros(len(positions), dtype=int)
            return positions, rotations, np.zeros(len(positions), dtype=bool)
        cfg = self.config
        step = positions - self._positions
        jump_sq = np.einsum("ij,ij->i", step, step)           # (einsum: norm is slow at n=5)
        far = jump_sq > cfg.max_jump_m ** 2
        if not far.any():                                     # the common case: all taken
            self._positions[:], self._candidate[:], self._held[:] = positions, positions, 0
            if rotations is not None:
                self._rotations = rotations.copy()
            return self._positions.copy(), rotations, far
        jump = np.sqrt(jump_sq)
        since = positions - self._candidate
        confirmed = np.einsum("ij,ij->i", since, since) <= cfg.max_jump_m ** 2
        held = far & ~confirmed & (self._held < cfg.max_held_frames)
        limited = far & ~held
        self._candidate = positions.copy()
        self._held = np.where(held, self._held + 1, 0)
        accepted = positions.copy()
        accepted[limited] = self._positions[limited] + step[limited] * (
            cfg.max_jump_m / jump[limited])[:, None]
        self._accept(accepted, rotations, ~held)
        self.jump_frames += 1
        self.largest_jump_m = float(jump[far].max())
        return self._positions.copy(), self._out_rotations(rotations), far

    def _out_rotations(self, rotations: np.ndarray | None) -> np.ndarray | None:
        if rotations is None:
            return None
        return self._rotations.copy() if self._rotations is not None else rotations

    def _accept(self, positions: np.ndarray, rotations: np.ndarray | None,
                take: np.ndarray) -> None:
        self._positions[take] = positions[take]
        if rotations is not None:
            if self._rotations is None:
                self._rotations = rotations.copy()
            else:
                self._rotations[take] = rotations[take]
