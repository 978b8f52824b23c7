"""The replay policy: each observation answered with the recorded action chunk of the same sim
episode, for proving the data path exact (``star-eval --replay``, the policy node's
``replay_dataset`` parameter).

An exported sim episode knows its task, seed and episode start (``star_teleop.dataset.sim_origin``).
Given the episode being run (from ``/star/episode_status``) and an observation (when it was
sampled, ``Snapshot.observed_ns``, and the state it shows), the replay policy takes the dataset
episode of that task and seed, the frame built from that observation (the first whose tick is at
or after the observation's time since episode start: the export takes each sample at the next
tick, half a period later), the recorded absolute targets from that frame on exactly as
training does (``training.data.absolute_chunk``), and passes them through the dataset's
normalization and back as a checkpoint's model output would be. The node then does what it
does with any chunk: safety, chunk execution with latency skipping.
In closed loop in the sim, the robot should then do what the expert did: any other outcome is
a bug in the path from recording to command.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from star_msgs_py.contract import ACTION_HORIZON
from star_msgs_py.vectors import ACTIVE_MASK
from star_teleop.dataset import layout
from star_teleop.dataset.reader import episode_paths, open_episode
from star_teleop.dataset.sim_origin import SimOrigin

from ..training.data import absolute_chunk, dataset_norm_stats


class ReplayError(ValueError):
    """No recorded chunk for this observation (no episode known, or none of its seed)."""


@dataclass(frozen=True)
class ReplayEpisode:
    """One exported sim episode: its origin, frame times since episode start, actions."""

    name: str
    origin: SimOrigin
    elapsed_ns: np.ndarray       # (T,) int64 tick - episode start
    action: np.ndarray           # (T, 64) absolute

    def frame_of(self, observed_ns: int) -> int:
        """The frame an observation sampled ``observed_ns`` after episode start became: the
        first whose tick is at or after it (the first frame before the recording began, the
        last after it ended)."""
        return min(int(np.searchsorted(self.elapsed_ns, observed_ns, side="left")),
                   len(self.elapsed_ns) - 1)

    @property
    def end_s(self) -> float:
        """Time of the last frame since episode start (s)."""
        return float(self.elapsed_ns[-1]) / 1e9


def read_replay_episode(path: str | Path) -> ReplayEpisode | None:
    """One exported episode file as a ReplayEpisode; None if it is not of a sim episode."""
    with open_episode(path) as h5:
        origin = SimOrigin.from_attributes(h5.attrs)
        if origin is None:
            return None
        ticks = h5[layout.TIMESTAMPS][:].astype(np.int64)
        return ReplayEpisode(Path(path).stem, origin, ticks - origin.episode_start_ns,
                             h5[layout.ACTION][:])


def load_replay_episodes(dataset_dir: str | Path) -> dict[tuple[str, int], ReplayEpisode]:
    """The dataset's sim episodes by (task, seed); the first by file name where a seed repeats."""
    episodes: dict[tuple[str, int], ReplayEpisode] = {}
    for path in episode_paths(dataset_dir):
        episode = read_replay_episode(path)
        if episode is not None:
            episodes.setdefault((episode.origin.sim_task, episode.origin.seed), episode)
    if not episodes:
        raise ReplayError(f"{dataset_dir} has no sim episodes (episode files with a seed: "
                          "recordings of /star/episode_status, exported by star-export)")
    return episodes


class ReplayPolicy:
    """Recorded chunks of the running sim episode, normalized and unnormalized like a model's."""

    def __init__(self, dataset_dir: str | Path, horizon: int = ACTION_HORIZON):
        self.dataset_dir = Path(dataset_dir)
        self.horizon = horizon
        self.norm_stats = dataset_norm_stats(self.dataset_dir)
        self.episodes = load_replay_episodes(self.dataset_dir)
        self.served: Counter[tuple[str, int]] = Counter()   # chunks per (task, seed)
        self._running: tuple[str, int, int] | None = None    # task, seed, episode start (ns)

    def start_episode(self, task: str, seed: int, episode_start_ns: int) -> None:
        """The sim episode now running (from its episode status)."""
        self._running = (str(task), int(seed), int(episode_start_ns))

    def chunk(self, observed_ns: int) -> np.ndarray:
        """The (H, 64) chunk of targets for an observation sampled at ``observed_ns`` (sim
        time); raises ReplayError when there is none."""
        running = self._running
        if running is None:
            raise ReplayError("no episode status received yet: which episode to replay is unknown")
        task, seed, start_ns = running
        episode = self.episodes.get((task, seed))
        if episode is None:
            raise ReplayError(f"{self.dataset_dir} has no episode of {task} seed {seed}")
        if observed_ns < start_ns:
            raise ReplayError(f"observation at {observed_ns} ns precedes the episode's start "
                              f"({start_ns} ns)")
        targets, _ = absolute_chunk(episode.action, episode.frame_of(observed_ns - start_ns),
                                    self.horizon)
        stats, mode = self.norm_stats.action, self.norm_stats.mode
        out = stats.unnormalize(stats.normalize(targets, mode), mode)
        out[:, ~ACTIVE_MASK] = 0.0                  # as VTLAPolicy.infer
        self.served[(task, seed)] += 1
        return out
