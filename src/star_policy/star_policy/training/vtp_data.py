"""VTP pretraining pairs from an exported STAR dataset: (wrist image, tactile image) of one hand.

Sample ``(episode, t, hand)`` is the hand's wrist camera image of frame t, letterboxed to the
tactile image's size and scaled to [-1, 1] exactly as the policy's ``ObservationBuilder`` does
(``resize_with_pad``), with that hand's tactile image (star_msgs_py.taxels). As the paper
selects them (appendix, "Training Details"), only frames whose tactile signal is non-zero are
used: some taxel of that hand reads a force above zero. Both hands' pairs go to the same
encoder. Forces (a few KB per frame) are read once to index the pairs; images lazily, with one
``h5py.File`` per DataLoader worker.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from star_msgs_py.contract import SIDES
from star_teleop.dataset import layout
from star_teleop.dataset.reader import EpisodeFiles, episode_paths, open_episode

from ..model.preprocessing import resize_with_pad


def wrist_camera(side: str) -> str:
    """The wrist camera of a hand ("left" -> "left_wrist_camera")."""
    return f"{side}_wrist_camera"


class VTPPairDataset(torch.utils.data.Dataset):
    """Every (frame, hand) with touch: ``(wrist (3, S, S) in [-1, 1], tactile (S, S, 3))``."""

    def __init__(self, dataset_dir: str | Path, image_size: int = 224):
        self.dataset_dir, self.image_size = Path(dataset_dir), image_size
        self.paths = episode_paths(self.dataset_dir)
        if not self.paths:
            raise FileNotFoundError(f"no episodes in {self.dataset_dir / layout.EPISODES_DIR}")
        pairs, self.frames = [], 0
        for e, path in enumerate(self.paths):
            with open_episode(path) as h5:
                for h, side in enumerate(SIDES):
                    touched = (h5[layout.tactile_force_key(side)][:] > 0).any(axis=1)   # (T,)
                    self.frames += len(touched)
                    pairs += [(e, int(t), h) for t in np.flatnonzero(touched)]
        if not pairs:
            raise ValueError(f"{self.dataset_dir}: no frame with a non-zero tactile signal "
                             "(VTP trains on frames with touch)")
        self.pairs = np.asarray(pairs, dtype=np.int64)          # (N, 3) episode, frame, hand
        self.files = EpisodeFiles(self.paths)

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        e, t, h = (int(v) for v in self.pairs[index])
        h5, side = self.files[e], SIDES[h]
        wrist = resize_with_pad(h5[layout.image_key(wrist_camera(side))][t], self.image_size)
        tactile = torch.from_numpy(np.asarray(h5[layout.tactile_image_key(side)][t],
                                              dtype=np.float32))
        return wrist, tactile
