"""A pinch that closes by touch: the expert feels the object as an operator does.

The hand command moves along a line from an open to a closed configuration; the closure s (0
open, 1 closed, up to ``s_max`` beyond) is raised while the weaker of the two pinching pads
reads less than ``target_n`` newtons on its taxels and lowered when it reads more, at most
``step`` per tick. So the grip is the same gentle squeeze whatever the object's width, and a
slipping object is squeezed harder before it falls.
"""
from __future__ import annotations

import numpy as np

from star_msgs_py.taxels import default_layout
from star_msgs_py.vectors import HAND_SLICES

from .script import Observation

PAD_REGIONS = {"thumb": ("thumb_distal", "thumb_proximal"),
               "index": ("index_distal", "index_middle"),
               "middle": ("middle_distal", "middle_middle")}


class PinchGrip:
    """Touch-regulated closure of one hand between ``open_q`` and ``closed_q`` (10,)."""

    def __init__(self, side: str, open_q, closed_q, *, fingers=("thumb", "index"),
                 target_n: float = 2.0, gain: float = 0.05, step: float = 0.06,
                 s_max: float = 1.3):
        layout = default_layout()
        self.side = side
        self.open, self.closed = np.asarray(open_q, float), np.asarray(closed_q, float)
        self.pads = [[layout.region_slice(r) for r in PAD_REGIONS[f]] for f in fingers]
        self.target_n, self.gain, self.step, self.s_max = target_n, gain, step, s_max
        self.s = 0.0

    def forces(self, obs: Observation) -> list[float]:
        """Normal force (N) each pinching pad reads."""
        taxels = obs.tactile.get(self.side)
        if taxels is None:
            return [0.0] * len(self.pads)
        return [float(sum(taxels[r].sum() for r in pad)) for pad in self.pads]

    def hand(self) -> np.ndarray:
        return self.open + self.s * (self.closed - self.open)

    def squeeze(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        """A :class:`~.script.Phase` ``react``: adjust the closure by touch, command it."""
        error = self.target_n - min(self.forces(obs))
        self.s = float(np.clip(self.s + np.clip(self.gain * error, -self.step, self.step),
                               0.0, self.s_max))
        return self.hold(obs, command)

    def hold(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        """A ``react`` that keeps the current closure."""
        out = np.array(command, dtype=np.float64)
        out[HAND_SLICES[self.side]] = self.hand()
        return out

    def release(self, obs: Observation, command: np.ndarray) -> np.ndarray:
        """A ``react`` that forgets the closure (the hand's target comes from the phase)."""
        self.s = 0.0
        return command
