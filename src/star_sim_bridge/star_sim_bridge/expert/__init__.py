"""Scripted experts for the simulated tasks (no ROS): demonstrations without a human, for
training data and tests. They are privileged: the node gives them the sim's ground truth of
the task objects beside the robot's measured state and touch.

Each task has a planner module (:data:`PLANNERS`) whose ``plan(task, first, config, variation,
geometry)`` returns an :class:`~.base.Expert` for one episode, built from the first
observation after the reset. Configured in config/experts/<task>.yaml (and variation.yaml); a
task without a planner or configuration raises :class:`NoExpertError`.
"""
from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import yaml

from star_msgs_py.paths import config_path

from ..tasks.spec import TaskSpec
from .base import Attempts, Expert, NoExpertError  # noqa: F401
from .hand_geometry import HandGeometry
from .script import Observation, Phase, Script  # noqa: F401
from .variation import Variation

PLANNERS = {"earbud_flipping": "earbud", "stacked_book_retrieval": "books",
            "postcard_retrieval": "postcard", "multi_object_grasping": "multi_object"}
"""Task name -> module of this package with its ``plan`` function."""


def load_expert_config(directory: str | Path | None = None) -> dict:
    """``{task or "variation": settings}`` from the YAML files of ``directory`` (default
    config/experts/): one file per task, named after it."""
    folder = Path(directory) if directory else config_path("experts")
    config = {}
    for path in sorted(folder.glob("*.yaml")):
        with open(path, encoding="utf-8") as handle:
            config[path.stem] = yaml.safe_load(handle) or {}
    return config


def plan_episode(task: TaskSpec, seed: int, first: Observation, config: dict | None = None, *,
                 variation_seed: int = 0, variation_scale: float | None = None,
                 geometry: HandGeometry | None = None) -> Expert:
    """The expert for one episode of ``task`` (scene ``seed``), from its first observation.

    ``variation_seed`` picks the demonstration's own variation (timing, offsets) of the scene;
    ``variation_scale`` (default: config ``variation.scale``) scales it, 0 turns it off.
    """
    config = load_expert_config() if config is None else config
    if task.name not in PLANNERS or task.name not in config:
        known = sorted(set(PLANNERS) & set(config))
        raise NoExpertError(f"no scripted expert for task {task.name!r} (experts: {known})")
    module = importlib.import_module(f".{PLANNERS[task.name]}", __name__)
    scale = (float((config.get("variation") or {}).get("scale", 1.0)) if variation_scale is None
             else float(variation_scale))
    if not scale >= 0.0:
        raise ValueError(f"variation scale must be >= 0, got {scale}")
    variation = Variation(np.random.default_rng([int(seed), int(variation_seed)]), scale)
    return module.plan(task, first, config[task.name], variation, geometry or HandGeometry())
