"""Training checkpoints: the model checkpoint format plus what resuming needs.

::

    <run>/checkpoints/<step, 8 digits>/   a model checkpoint (model.checkpoint: config.yaml,
                                          model.safetensors, norm_stats.json, tokenizer, the
                                          weight EMA's ema.safetensors) plus
        train_state.safetensors           the optimizer's tensors (AdamW moments and step counts)
        train_state.json                  step, optimizer param groups, the training recipe, data
    <run>/checkpoints/last -> <step>      the newest complete checkpoint (symlink)

A checkpoint directory is written under a temporary name and renamed when complete, so a crash
never leaves a half-written ``last``. ``VTLAPolicy.from_checkpoint`` loads any step directory
(or ``last``). Nothing is pickled.
"""
from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_file

from ..model.checkpoint import read_tensors, save_checkpoint
from ..model.normalization import NormStats
from ..model.tokenizer import Tokenizer
from ..model.vtla import VTLAModel

CHECKPOINTS_DIR = "checkpoints"
LAST = "last"
STATE_TENSORS = "train_state.safetensors"
STATE_JSON = "train_state.json"


def checkpoint_dir(run_dir: str | Path, step: int) -> Path:
    return Path(run_dir) / CHECKPOINTS_DIR / f"{step:08d}"


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The run's newest complete checkpoint directory, or None."""
    last = Path(run_dir) / CHECKPOINTS_DIR / LAST
    return last.resolve() if last.is_dir() else None


def optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """The optimizer's state as flat tensors ``state.<param>.<name>`` plus its param groups."""
    sd = optimizer.state_dict()
    tensors, scalars = {}, {}
    for pid, entries in sd["state"].items():
        for name, value in entries.items():
            if torch.is_tensor(value):
                tensors[f"state.{pid}.{name}"] = value.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{name}"] = value
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def restore_optimizer(optimizer: torch.optim.Optimizer, tensors: dict[str, torch.Tensor],
                      meta: dict) -> None:
    state: dict[int, dict[str, Any]] = {}
    for key, value in tensors.items():
        _, pid, name = key.split(".", 2)
        state.setdefault(int(pid), {})[name] = value
    for key, value in meta.get("scalars", {}).items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value
    optimizer.load_state_dict({"state": state, "param_groups": meta["param_groups"]})


def save_training_checkpoint(run_dir: str | Path, step: int, model: VTLAModel,
                             norm_stats: NormStats, tokenizer: Tokenizer,
                             optimizer: torch.optim.Optimizer, info: dict[str, Any],
                             keep_last: int = 0,
                             ema_state: dict[str, torch.Tensor] | None = None,
                             model_state: dict[str, torch.Tensor] | None = None) -> Path:
    """Write checkpoint ``step`` (model + optimizer + ``info``, the weight EMA's state dict
    when given), point ``last`` at it, and keep only the newest ``keep_last`` step directories
    (0: keep all). ``model_state`` replaces ``model.state_dict()`` (FSDP: the gathered
    weights); ``optimizer`` None stores no optimizer state."""
    return write_step_checkpoint(
        run_dir, step,
        lambda d: save_checkpoint(d, model, norm_stats, tokenizer, ema_state, model_state),
        optimizer, info, keep_last)


def write_step_checkpoint(run_dir: str | Path, step: int, write_model: Callable[[Path], Any],
                          optimizer: torch.optim.Optimizer | None, info: dict[str, Any],
                          keep_last: int = 0) -> Path:
    """The checkpoint protocol for any model: ``write_model(directory)`` writes its files into
    the partial directory, the optimizer state and ``info`` join them, then the rename, the
    ``last`` link and pruning to ``keep_last``."""
    final = checkpoint_dir(run_dir, step)
    partial = final.with_name(final.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    write_model(partial)
    tensors, meta = (optimizer_tensors(optimizer) if optimizer is not None
                     else ({}, {"param_groups": [], "scalars": {}, "optimizer": "not saved"}))
    save_file(tensors, str(partial / STATE_TENSORS))
    (partial / STATE_JSON).write_text(json.dumps({"step": step, **meta, **info}, indent=1) + "\n",
                                      encoding="utf-8")
    shutil.rmtree(final, ignore_errors=True)
    os.replace(partial, final)
    link = final.parent / LAST
    tmp = final.parent / f".{LAST}.tmp"
    if tmp.is_symlink() or tmp.exists():
        tmp.unlink()
    tmp.symlink_to(final.name)
    os.replace(tmp, link)
    if keep_last > 0:
        steps = sorted(p for p in final.parent.iterdir() if p.is_dir() and p.name.isdigit()
                       and not p.is_symlink())
        for old in steps[:-keep_last]:
            shutil.rmtree(old)
    return final


def load_training_state(directory: str | Path, optimizer: torch.optim.Optimizer) -> dict:
    """Restore the optimizer from a training checkpoint; returns its train_state.json."""
    directory = Path(directory)
    meta = json.loads((directory / STATE_JSON).read_text(encoding="utf-8"))
    restore_optimizer(optimizer, read_tensors(directory / STATE_TENSORS), meta)
    return meta
