"""Builders for the policy tests: a small exported dataset of synthetic contract traffic, and
tiny checkpoints whose actions are small (or NaN) by construction."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import torch

from synthetic_episodes import full_episode_stamps, write_episode
from star_msgs_py.contract import STATE_DIM
from star_msgs_py.vectors import ACTIVE_DIM, EE_SLICES
from star_policy.model.checkpoint import save_checkpoint
from star_policy.model.config import load_config
from star_policy.model.normalization import NormStats, VectorStats
from star_policy.model.tokenizer import BuiltinTokenizer
from star_policy.model.vtla import VTLAModel
from star_sim_bridge.config import SimConfig
from star_sim_bridge.expert.rollout import measured_state
from star_sim_bridge.simulator import Simulation
from star_teleop.dataset.export import export_episode, write_dataset_index
from star_teleop.dataset.settings import ExportSettings
from star_teleop.recording.synthetic_traffic import SyntheticRobot

TINY_OVERRIDES = {"max_token_len": 224}   # the training recipe's: fits every task instruction


def synthetic_dataset(root: Path, episodes: int = 2, seconds: float = 2.0) -> Path:
    """``root/dataset``: ``episodes`` exported episodes of synthetic traffic (30 Hz frames)."""
    settings = ExportSettings.from_file()
    dataset = root / "dataset"
    for k in range(episodes):
        mcap = write_episode(root / "mcap", SyntheticRobot(seed=k, image_scale=0.1),
                             full_episode_stamps(seconds), name=f"synthetic_{k}")
        export_episode(mcap, dataset, settings, progress=False)
    write_dataset_index(dataset, settings)
    return dataset


@functools.cache
def home_state() -> np.ndarray:
    """(64,) the simulated robot's state after a reset (every task starts there)."""
    sim = Simulation(SimConfig.load(None, task="earbud_flipping", seed=0, realtime=False,
                                    render={"width": 32, "height": 32}))
    return measured_state(sim).astype(np.float64)


def small_action_stats(position_m: float = 0.003, joint_rad: float = 0.01) -> NormStats:
    """Norm stats under which any normalized action in [-1, 1] unnormalizes to targets at most
    ``position_m`` / ``joint_rad`` and a small rotation away from :func:`home_state`."""
    center, half = home_state().copy(), np.zeros(STATE_DIM)
    half[:ACTIVE_DIM] = joint_rad
    for ee in EE_SLICES.values():
        half[ee.start:ee.start + 3] = position_m
        half[ee.start + 3:ee.stop] = 1e-3
    action = VectorStats(center, half, center - half, center + half)
    state = VectorStats(np.zeros(STATE_DIM), np.ones(STATE_DIM), -np.ones(STATE_DIM),
                        np.ones(STATE_DIM))
    return NormStats(state, action, "quantile")


def tiny_checkpoint(directory: Path, *, nan: bool = False, seed: int = 0, **stats) -> Path:
    """A tiny (untrained, seeded) model checkpoint with :func:`small_action_stats`; ``nan``
    makes every action NaN (the model's output bias)."""
    torch.manual_seed(seed)
    model = VTLAModel(load_config("tiny", overrides=TINY_OVERRIDES))
    if nan:
        with torch.no_grad():
            model.action_out.bias.fill_(float("nan"))
    return save_checkpoint(directory, model, small_action_stats(**stats), BuiltinTokenizer())
