"""Offline chunk error: how far a policy's chunks are from the recorded actions on dataset frames.

For a frame t of an exported episode, the policy sees the frame's observation (the training
sample's: ``ChunkDataset.raw_observation``) and answers a chunk of targets; with unit
quaternions (``vectors.as_targets``, as the policy node does), it is compared step by step
with the recorded actions t..t+H-1 (``training.data.absolute_chunk``; steps past the
episode's end are left out). Errors per dimension group, averaged over both arms or hands and
every compared step: EE position (mm, Euclidean), EE rotation (deg, the angle between the
quaternions), hand joints (rad, mean absolute over the 10 joints). ``steps`` limits the
comparison to a chunk's first steps (e.g. what the node executes before it replans).

The same numbers for a chunk that holds the current state (every target the state) give the scale:
how far the recorded actions move within the compared steps.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from star_msgs_py import rotations
from star_msgs_py.contract import SIDES
from star_msgs_py.vectors import EE_SLICES, HAND_SLICES, as_targets

from ..training.data import absolute_chunk

GROUPS = ("position_mm", "rotation_deg", "hand_rad")


@dataclass(frozen=True)
class ChunkErrors:
    """Mean errors per group over the compared steps of every chunk."""

    position_mm: float
    rotation_deg: float
    hand_rad: float
    chunks: int
    steps: int          # compared steps per chunk at most

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def chunk_errors(predicted: np.ndarray, recorded: np.ndarray, valid: np.ndarray,
                 steps: int | None = None) -> ChunkErrors:
    """Errors of absolute chunks ``predicted`` against ``recorded`` (both (N, H, 64)) where
    ``valid`` (N, H) is true, over the first ``steps`` steps of each chunk (None: all)."""
    predicted, recorded = np.asarray(predicted, np.float64), np.asarray(recorded, np.float64)
    if predicted.shape != recorded.shape or predicted.ndim != 3:
        raise ValueError(f"chunks must both be (N, H, 64), got {predicted.shape} and "
                         f"{recorded.shape}")
    keep = np.asarray(valid, bool).copy()
    if keep.shape != predicted.shape[:2]:
        raise ValueError(f"valid must be {predicted.shape[:2]}, got {keep.shape}")
    if steps is not None:
        keep[:, steps:] = False
    if not keep.any():
        raise ValueError("no valid step to compare")
    position, rotation, hand = [], [], []
    for side in SIDES:
        ee, joints = EE_SLICES[side], HAND_SLICES[side]
        p, r = predicted[keep], recorded[keep]
        position.append(np.linalg.norm(p[:, ee][:, :3] - r[:, ee][:, :3], axis=1))
        rotation.append(rotations.angle_between(rotations.normalize(p[:, ee][:, 3:]),
                                                rotations.normalize(r[:, ee][:, 3:])))
        hand.append(np.abs(p[:, joints] - r[:, joints]).mean(axis=1))
    return ChunkErrors(float(1e3 * np.mean(position)), float(np.degrees(np.mean(rotation))),
                       float(np.mean(hand)), len(predicted),
                       predicted.shape[1] if steps is None else min(steps, predicted.shape[1]))


def offline_chunk_errors(infer: Callable[[int], np.ndarray], dataset, frames: Sequence[int],
                         steps: Sequence[int | None] = (None,)) -> dict:
    """``infer(index) -> (H, 64)`` chunk of targets for the dataset sample ``index`` (a
    ``training.data.ChunkDataset``); errors of its chunks on ``frames`` (flat sample indices)
    for each entry of ``steps``, and those of holding the current state (``hold``), as
    ``{"policy": {steps: ChunkErrors}, "hold": {...}}`` (key ``"all"`` for None)."""
    predicted, recorded, held, valid = [], [], [], []
    horizon = dataset.cfg.action_horizon
    for index in frames:
        e, t = dataset.locate(int(index))
        episode = dataset.episodes[e]
        chunk, ok = absolute_chunk(episode.action, t, horizon)
        state = episode.state[t]
        predicted.append(as_targets(np.asarray(infer(int(index)))))
        held.append(np.broadcast_to(state, chunk.shape))
        recorded.append(chunk)
        valid.append(ok)
    out: dict = {"policy": {}, "hold": {}}
    for n in steps:
        key = "all" if n is None else int(n)
        out["policy"][key] = chunk_errors(np.stack(predicted), np.stack(recorded),
                                          np.stack(valid), n)
        out["hold"][key] = chunk_errors(np.stack(held), np.stack(recorded), np.stack(valid), n)
    return out
