"""Training samples from an exported STAR dataset (``star-export``: 30 Hz HDF5 episodes).

Sample ``(episode, t)`` holds the observation of frame t (three camera images, both tactile
images, the state, the instruction; turned into model inputs by the model's own
``ObservationBuilder``, so training and the policy node preprocess identically) and its targets:

* actions: the absolute targets ``action[t:t+H]`` (star_msgs_py.vectors) normalized with the
  dataset's ``action_chunk`` statistics; past the episode's last frame the chunk is padded with the last
  action and those steps are marked invalid (``action_valid``), so the loss ignores them;
* future tactile forces at steps 1..H after t (the model picks T_S = {10, ..., 50} or the DFTP
  steps), padded with the last frame's forces: at the end of a demonstration the contact state
  is the one it ends in.

Episode files are opened lazily in each process (one ``h5py.File`` per DataLoader worker);
state, action, forces and instructions (a few KB per frame) are read once up front. Where an
episode's stored tactile images are the taxel layout's images of its forces (checked when it is
loaded), they are drawn from the forces in memory: exactly the same arrays, without
decompressing 600 KB per image (about a tenth of a training step of the ``sim`` preset here).
"""
from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch

from star_msgs_py.contract import ACTION_HORIZON, SIDES
from star_msgs_py.taxels import TaxelLayout, default_layout
from star_teleop.dataset import layout
from star_teleop.dataset.norm_stats import NORM_STATS_VERSION
from star_teleop.dataset.reader import EpisodeFiles, episode_paths, open_episode

from ..model.config import ModelConfig
from ..model.normalization import NormStats, VectorStats
from ..model.preprocessing import ObservationBuilder, RawObservation
from ..model.tokenizer import Tokenizer
from ..model.vtla import Observation


ACTION_STATS = {"pooled": "action_chunk", "per_step": "action_chunk_per_step"}


def dataset_norm_stats(dataset_dir: str | Path, mode: str = "quantile",
                       action_stats: str = "pooled") -> NormStats:
    """The policy's statistics from the dataset's norm_stats.json: the state, and for actions the
    ``action_chunk`` targets the policy predicts, pooled over the chunk steps (openpi) or per
    step (``action_stats="per_step"``)."""
    path = Path(dataset_dir) / layout.NORM_STATS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {dataset_dir} a star-export dataset?")
    doc = json.loads(path.read_text(encoding="utf-8"))
    if doc.get("version", 1) < NORM_STATS_VERSION:
        raise ValueError(f"{path} is version {doc.get('version', 1)}: its action statistics "
                         "predate absolute targets (the policy's action form since version "
                         f"{NORM_STATS_VERSION}); export the dataset again (star-export)")
    key = ACTION_STATS[action_stats]
    if key not in doc:
        raise FileNotFoundError(f"{path} has no {key} statistics (exported by an older "
                                f"star-export): export the dataset again")
    return NormStats(VectorStats.from_dict(doc["state"]), VectorStats.from_dict(doc[key]), mode)


def absolute_chunk(action: np.ndarray, t: int, horizon: int = ACTION_HORIZON
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The recorded absolute actions of steps t..t+H-1 (H, 64) of an episode's action (T, 64),
    the last one repeated past the end, and which steps exist (H,)."""
    frames = len(action)
    if not 0 <= t < frames:
        raise IndexError(f"frame {t} outside an episode of {frames} frames")
    steps = t + np.arange(horizon)
    return action[np.minimum(steps, frames - 1)], steps < frames


def chunk_targets(action: np.ndarray, forces: np.ndarray, t: int,
                  horizon: int = ACTION_HORIZON) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets of frame ``t`` of one episode (action (T, 64), forces (T, 2, 268)):
    action chunk (H, 64) (absolute, not normalized), valid mask (H,), future forces (2, H, 268)
    at steps t+1..t+H. Past the end the last action / forces repeat (the action steps invalid)."""
    chunk, valid = absolute_chunk(action, t, horizon)
    future = forces[np.minimum(t + 1 + np.arange(horizon), len(forces) - 1)]
    return chunk, valid, np.ascontiguousarray(future.transpose(1, 0, 2))


@dataclass
class _Episode:
    path: Path
    state: np.ndarray         # (T, 64)
    action: np.ndarray        # (T, 64)
    forces: np.ndarray        # (T, 2, 268)
    instruction: np.ndarray   # (T,) str
    tactile_from_forces: bool  # the stored tactile images are the layout's images of ``forces``


def tactile_images_match(h5, forces: np.ndarray, taxels: TaxelLayout) -> bool:
    """Whether an episode's stored tactile images are ``taxels``' images of its forces (T, 2, N),
    compared on each hand's frame of most force (the frame that exercises every channel)."""
    for i, side in enumerate(SIDES):
        t = int(np.argmax(forces[:, i].sum(axis=-1)))
        if not np.array_equal(h5[layout.tactile_image_key(side)][t], taxels.tactile_image(forces[t, i])):
            return False
    return True


@dataclass
class TrainingBatch:
    """Model inputs and targets of B samples (collated) or one sample (B = 1)."""

    observation: Observation
    actions: torch.Tensor        # (B, H, 64) normalized action targets
    action_valid: torch.Tensor   # (B, H) bool
    future_forces: torch.Tensor  # (B, 2, H, 268) newtons

    @property
    def batch_size(self) -> int:
        return self.actions.shape[0]


def collate(samples: Sequence[TrainingBatch]) -> TrainingBatch:
    """Concatenate samples along the batch axis (DataLoader ``collate_fn``)."""
    obs = {f.name: None if getattr(samples[0].observation, f.name) is None else
           torch.cat([getattr(s.observation, f.name) for s in samples])
           for f in fields(Observation)}
    return TrainingBatch(Observation(**obs), torch.cat([s.actions for s in samples]),
                         torch.cat([s.action_valid for s in samples]),
                         torch.cat([s.future_forces for s in samples]))


class ChunkDataset(torch.utils.data.Dataset):
    """Every frame of every episode of a dataset directory, as a :class:`TrainingBatch` of one."""

    def __init__(self, dataset_dir: str | Path, cfg: ModelConfig, tokenizer: Tokenizer,
                 norm_stats: NormStats):
        self.dataset_dir = Path(dataset_dir)
        self.paths = episode_paths(self.dataset_dir)
        if not self.paths:
            raise FileNotFoundError(f"no episodes in {self.dataset_dir / layout.EPISODES_DIR}")
        self.cfg, self.norm_stats = cfg, norm_stats
        self.builder = ObservationBuilder(cfg, tokenizer, norm_stats)
        self.taxels = default_layout()
        self.episodes = [self._load(p) for p in self.paths]
        lengths = np.array([len(e.state) for e in self.episodes])
        self._starts = np.concatenate([[0], np.cumsum(lengths)])
        self.files = EpisodeFiles(self.paths)

    def _load(self, path: Path) -> _Episode:
        with open_episode(path) as h5:
            forces = np.stack([h5[layout.tactile_force_key(s)][:] for s in SIDES], axis=1)
            derivable = self.cfg.recipe.use_tactile and tactile_images_match(h5, forces, self.taxels)
            return _Episode(path, h5[layout.STATE][:], h5[layout.ACTION][:], forces,
                            h5[layout.INSTRUCTION].asstr()[:], derivable)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(episode number, frame) of a flat sample index."""
        if not 0 <= index < len(self):
            raise IndexError(f"sample {index} outside a dataset of {len(self)} frames")
        episode = int(np.searchsorted(self._starts, index, side="right") - 1)
        return episode, int(index - self._starts[episode])

    def episode_samples(self, episode: int) -> range:
        """The flat sample indices of one episode's frames."""
        return range(int(self._starts[episode]), int(self._starts[episode + 1]))

    def raw_observation(self, index: int) -> RawObservation:
        """The contract-level observation of a sample (what the robot would give the policy)."""
        e, t = self.locate(index)
        h5 = self.files[e]
        images = {name: h5[layout.image_key(name)][t] for name in self.cfg.vision.cameras}
        episode = self.episodes[e]
        if not self.cfg.recipe.use_tactile:
            tactile = None
        elif episode.tactile_from_forces:
            tactile = self.taxels.tactile_image(episode.forces[t])
        else:
            tactile = np.stack([h5[layout.tactile_image_key(s)][t] for s in SIDES])
        return RawObservation(images, tactile, episode.state[t], str(episode.instruction[t]))

    def __getitem__(self, index: int) -> TrainingBatch:
        e, t = self.locate(index)
        episode = self.episodes[e]
        chunk, valid, future = chunk_targets(episode.action, episode.forces, t,
                                             self.cfg.action_horizon)
        actions = self.norm_stats.action.normalize(chunk, self.norm_stats.mode)
        return TrainingBatch(self.builder([self.raw_observation(index)]),
                             torch.from_numpy(actions)[None], torch.from_numpy(valid)[None],
                             torch.from_numpy(future)[None])


class StepBatchSampler(torch.utils.data.Sampler[list[int]]):
    """The sample indices of training steps ``start_step .. steps - 1``: each epoch is a seeded
    permutation of the dataset (``default_rng([seed, epoch])``) and batches run across epoch
    boundaries, so step s always gets the same batch: a resumed run sees what it would have.
    With ``world`` > 1 processes, rank ``rank`` gets its even share of that global batch
    (samples ``[rank b, (rank + 1) b)``, b = batch_size / world)."""

    def __init__(self, num_samples: int, batch_size: int, seed: int, steps: int,
                 start_step: int = 0, *, rank: int = 0, world: int = 1):
        self.n, self.batch_size, self.seed = num_samples, batch_size, seed
        self.steps, self.start_step = steps, start_step
        self.rank, self.local = rank, batch_size // world
        self._epochs: dict[int, np.ndarray] = {}

    def _permutation(self, epoch: int) -> np.ndarray:
        if epoch not in self._epochs:
            if len(self._epochs) >= 2:          # a batch spans at most two epochs
                self._epochs.pop(min(self._epochs))
            self._epochs[epoch] = np.random.default_rng([self.seed, epoch]).permutation(self.n)
        return self._epochs[epoch]

    def batch(self, step: int) -> list[int]:
        positions = step * self.batch_size + np.arange(self.batch_size)
        return [int(self._permutation(int(p // self.n))[p % self.n]) for p in positions]

    def __iter__(self) -> Iterator[list[int]]:
        for step in range(self.start_step, self.steps):
            yield self.batch(step)[self.rank * self.local:(self.rank + 1) * self.local]

    def __len__(self) -> int:
        return max(self.steps - self.start_step, 0)
