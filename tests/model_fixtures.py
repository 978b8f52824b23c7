"""Builders of small, seeded VTLA model inputs for the model tests (no ROS)."""
from __future__ import annotations

import numpy as np
import torch

from star_msgs_py.contract import CAMERAS, STATE_DIM, TAXELS_PER_HAND
from star_msgs_py.taxels import default_layout
from star_msgs_py.vectors import ACTIVE_DIM
from star_policy.model.config import ModelConfig, load_config
from star_policy.model.normalization import NormStats
from star_policy.model.preprocessing import ObservationBuilder, RawObservation
from star_policy.model.tokenizer import BuiltinTokenizer
from star_policy.model.vtla import Observation, VTLAModel


def tiny_model(seed: int = 0, **overrides) -> VTLAModel:
    """The tiny preset with its adaRMS modulations randomised, so the expert is not a no-op at init."""
    torch.manual_seed(seed)
    model = VTLAModel(load_config("tiny", overrides=overrides or None))
    with torch.no_grad():
        for module in model.modules():
            if getattr(module, "modulation", None) is not None:
                module.modulation.weight.normal_(0.0, 0.05)
    return model.eval()


def contact_forces(rng: np.random.Generator, batch: int, fraction: float) -> np.ndarray:
    """(B, 2, 268) forces: a random ``fraction`` of taxels pressed at 0.5..5 N, the rest below contact."""
    forces = rng.uniform(0.0, 0.05, size=(batch, 2, TAXELS_PER_HAND)).astype(np.float32)
    pressed = rng.random((batch, 2, TAXELS_PER_HAND)) < fraction
    forces[pressed] = rng.uniform(0.5, 5.0, size=int(pressed.sum()))
    return forces


def raw_observation(rng: np.random.Generator, fraction: float = 0.2,
                    instruction: str = "flip the earbud case") -> RawObservation:
    images = {name: rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
              for name, cam in CAMERAS.items()}
    tactile = default_layout().tactile_image(contact_forces(rng, 1, fraction)[0])
    state = np.zeros(STATE_DIM, dtype=np.float32)
    state[:ACTIVE_DIM] = rng.uniform(-0.5, 0.5, ACTIVE_DIM)
    return RawObservation(images, tactile, state, instruction)


def observation(cfg: ModelConfig, batch: int = 2, fraction: float = 0.2, seed: int = 0) -> Observation:
    """A batch of random observations (random pixels, random contact, random state)."""
    rng = np.random.default_rng(seed)
    builder = ObservationBuilder(cfg, BuiltinTokenizer(cfg.state_bins), NormStats.identity())
    instructions = ["flip the earbud case", "retrieve the book from the stack", "open the box"]
    return builder([raw_observation(rng, fraction, instructions[i % 3]) for i in range(batch)])
