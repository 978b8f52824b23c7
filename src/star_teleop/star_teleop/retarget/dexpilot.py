"""DexPilot's retargeting objective (Handa et al. 2020, arXiv 1910.03135): the vectors, their
weights, and the automatic finger-close projection.

Points are ``[wrist, thumb, index, middle, ring, little]`` (wrist = the hand frame origin).
The 15 vectors are the 10 fingertip-to-fingertip vectors followed by the 5 wrist-to-fingertip
ones, in the order of dex-retargeting's DexPilotOptimizer so losses compare one to one:

* S1 (4): thumb minus each other fingertip - the "primary" pinch vectors;
* S2 (6): between two non-thumb fingertips;
* wrist (5): fingertip minus wrist.

Each vector's residual is ``|| r_robot - r_target ||`` under a Huber norm (dex-retargeting's
robust form of DexPilot's squared distance), weighted and averaged over the 15 vectors.

Auto-close (the projection): when the human thumb comes within ``project_dist`` of a finger
(released only beyond ``escape_dist``), that S1 target shrinks to ``pinch_distance`` with a high
weight so the robot pinch closes fully; two fingers both pinching the thumb and within
``spread_project_dist`` of each other get a ``spread_distance`` S2 target so they do not collide.
The STAR paper disables it (it hampers fine finger control): off by default.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hand_kinematics import FINGERS

NUM_FINGERS = len(FINGERS)


def _vector_pairs() -> tuple[np.ndarray, np.ndarray]:
    """(origin, task) point indices of the 15 DexPilot vectors (point 0 = wrist)."""
    origin, task = [], []
    for i in range(1, NUM_FINGERS):
        for j in range(i + 1, NUM_FINGERS + 1):
            origin.append(j)
            task.append(i)
    for i in range(1, NUM_FINGERS + 1):
        origin.append(0)
        task.append(i)
    return np.array(origin), np.array(task)


VECTOR_ORIGIN, VECTOR_TASK = _vector_pairs()
NUM_VECTORS = len(VECTOR_ORIGIN)                       # 15
NUM_PAIRS = NUM_FINGERS * (NUM_FINGERS - 1) // 2        # 10 fingertip-to-fingertip
NUM_S1 = NUM_FINGERS - 1                                # 4 thumb-to-finger
S2_PAIRS = np.array([(i, j) for i in range(NUM_S1 - 1) for j in range(i + 1, NUM_S1)])
"""For each S2 vector, the two S1 vectors (index into S1) of its fingers."""


def _selection() -> np.ndarray:
    """(15, 5) matrix S with vectors = S @ fingertip_positions (the wrist is the origin)."""
    selection = np.zeros((NUM_VECTORS, NUM_FINGERS))
    for k, (o, t) in enumerate(zip(VECTOR_ORIGIN, VECTOR_TASK)):
        selection[k, t - 1] += 1.0
        if o > 0:
            selection[k, o - 1] -= 1.0
    return selection


SELECTION = _selection()


def vectors(tip_positions: np.ndarray) -> np.ndarray:
    """The 15 DexPilot vectors (15, 3) of fingertip positions (5, 3) in the wrist frame."""
    return SELECTION @ tip_positions


@dataclass(frozen=True)
class AutoCloseConfig:
    """DexPilot's projection parameters (defaults: the paper's / dex-retargeting's values)."""

    enabled: bool = False
    project_dist: float = 0.03
    escape_dist: float = 0.05
    pinch_distance: float = 1e-4       # eta1
    spread_distance: float = 0.03      # eta2
    spread_project_dist: float = 0.03
    pinch_weight: float = 200.0
    spread_weight: float = 400.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.project_dist <= self.escape_dist:
            raise ValueError(f"auto_close needs 0 <= project_dist <= escape_dist, got "
                             f"{self.project_dist} and {self.escape_dist}")


@dataclass(frozen=True)
class VectorWeights:
    """Weights of the unprojected vectors: fingertip pairs and wrist-to-fingertip.

    DexPilot weighs every unprojected vector 1; dex-retargeting 0.5.0 raises the wrist vectors
    to 15 (= number of vectors) for a more intuitive mapping; the defaults follow it.
    """

    finger: float = 1.0
    wrist: float = 15.0

    def array(self) -> np.ndarray:
        return np.array([self.finger] * NUM_PAIRS + [self.wrist] * NUM_FINGERS, dtype=np.float64)


class DexPilotTargets:
    """Per-frame target vectors and weights, with the projection's hysteresis state."""

    def __init__(self, weights: VectorWeights = VectorWeights(),
                 auto_close: AutoCloseConfig = AutoCloseConfig()):
        self.auto_close = auto_close
        self.base_weights = weights.array()
        self.projected = np.zeros(NUM_PAIRS, dtype=bool)
        self.targets = np.zeros((NUM_VECTORS, 3))
        self.weights = self.base_weights.copy()

    def reset(self) -> None:
        self.projected[:] = False

    def update(self, human_tip_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Target vectors (15, 3) and weights (15,) for this frame's human fingertips."""
        np.matmul(SELECTION, human_tip_positions, out=self.targets)
        self.weights[:] = self.base_weights
        if not self.auto_close.enabled:
            return self.targets, self.weights
        cfg = self.auto_close
        pair = self.targets[:NUM_PAIRS]
        dist = np.linalg.norm(pair, axis=1)
        s1 = self.projected[:NUM_S1]
        s1[dist[:NUM_S1] < cfg.project_dist] = True
        s1[dist[:NUM_S1] > cfg.escape_dist] = False
        self.projected[NUM_S1:] = (s1[S2_PAIRS[:, 0]] & s1[S2_PAIRS[:, 1]]
                                   & (dist[NUM_S1:] <= cfg.spread_project_dist))
        length = np.where(np.arange(NUM_PAIRS) < NUM_S1, cfg.pinch_distance, cfg.spread_distance)
        weight = np.where(np.arange(NUM_PAIRS) < NUM_S1, cfg.pinch_weight, cfg.spread_weight)
        shrunk = pair * (length / (dist + 1e-6))[:, None]
        pair[self.projected] = shrunk[self.projected]
        self.weights[:NUM_PAIRS][self.projected] = weight[self.projected]
        return self.targets, self.weights


def huber(distance: np.ndarray, delta: float) -> np.ndarray:
    """Smooth-L1 / Huber of non-negative distances: ``d^2 / (2 delta)`` below delta, else ``d - delta/2``."""
    return np.where(distance < delta, 0.5 * distance * distance / delta, distance - 0.5 * delta)


def vector_loss(robot_tip_positions: np.ndarray, targets: np.ndarray, weights: np.ndarray,
                delta: float) -> float:
    """DexPilot's weighted vector loss of robot fingertips against target vectors."""
    residual = vectors(robot_tip_positions) - targets
    return float(np.sum(weights * huber(np.linalg.norm(residual, axis=1), delta)) / NUM_VECTORS)
