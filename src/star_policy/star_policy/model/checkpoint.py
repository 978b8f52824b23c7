"""Checkpoint directories: config.yaml, model.safetensors, norm_stats.json, tokenizer (never pickle).

::

    <dir>/config.yaml        the full ModelConfig (presets + ablation resolved)
    <dir>/model.safetensors  every parameter, in the dtype it was saved in
    <dir>/ema.safetensors    optional: the same tensors from the training run's weight EMA;
                             loading uses them when present (``use_ema=False``: the raw weights)
    <dir>/norm_stats.json    state / action normalization statistics
    <dir>/tokenizer.json     tokenizer kind (+ tokenizer.model for SentencePiece)

Loading checks the weights against the model the config describes, and optionally the config
against one the caller expects; any difference raises :class:`CheckpointMismatchError` naming
the keys. The project ships one checkpoint, ``config/policies/default/`` (:func:`ship_checkpoint`
writes it from a training run: its EMA weights as the only weights, plus its README).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import shutil

import torch
import yaml
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from star_msgs_py.paths import config_dir

from .config import ModelConfig, config_diff
from .errors import CheckpointFileError, CheckpointMismatchError, require_matching_state
from .normalization import NormStats
from .tokenizer import Tokenizer, load_tokenizer
from .vtla import VTLAModel

CONFIG_YAML = "config.yaml"
WEIGHTS = "model.safetensors"
EMA_WEIGHTS = "ema.safetensors"
FORMAT = "star-vtla"
FORMAT_VERSION = "1"


@dataclass
class Checkpoint:
    """Everything needed to run a trained model."""

    model: VTLAModel
    norm_stats: NormStats
    tokenizer: Tokenizer
    ema: bool = False          # the model holds the EMA weights


def save_checkpoint(directory: str | Path, model: VTLAModel, norm_stats: NormStats,
                    tokenizer: Tokenizer, ema_state: dict[str, torch.Tensor] | None = None,
                    model_state: dict[str, torch.Tensor] | None = None) -> Path:
    """Write a checkpoint directory (created if needed; existing files are replaced);
    ``ema_state`` (the model's state dict with averaged weights) goes to ema.safetensors;
    ``model_state`` replaces ``model.state_dict()`` (a sharded model's gathered weights)."""
    check_tokenizer(tokenizer, model.cfg)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / CONFIG_YAML).write_text(yaml.safe_dump(model.cfg.to_dict(), sort_keys=False),
                                         encoding="utf-8")
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION}
    state = model.state_dict() if model_state is None else model_state
    save_file(_cpu(state), str(directory / WEIGHTS), metadata=meta)
    if ema_state is not None:
        save_file(_cpu(ema_state), str(directory / EMA_WEIGHTS), metadata=meta)
    norm_stats.save(directory)
    tokenizer.save(directory)
    return directory


def read_config(directory: str | Path) -> ModelConfig:
    with open(Path(directory) / CONFIG_YAML, encoding="utf-8") as handle:
        return ModelConfig.from_dict(yaml.safe_load(handle))


def read_tensors(path: str | Path) -> dict[str, torch.Tensor]:
    """A safetensors file's tensors; :class:`CheckpointFileError` naming the file if it is not one
    (truncated by a full disk or an interrupted copy, another format)."""
    try:
        return load_file(str(path))
    except SafetensorError as exc:
        raise CheckpointFileError(f"{path}: not a readable safetensors file ({exc})") from exc


def load_checkpoint(directory: str | Path, *, expected_config: ModelConfig | None = None,
                    device: torch.device | str = "cpu", dtype: torch.dtype | None = None,
                    use_ema: bool = True) -> Checkpoint:
    """Load a checkpoint directory; ``dtype`` None keeps the saved dtype. The EMA weights are
    loaded instead of the raw ones when the checkpoint has them and ``use_ema``."""
    directory = Path(directory)
    if not (directory / WEIGHTS).is_file():
        raise FileNotFoundError(f"not a checkpoint directory (no {WEIGHTS}): {directory}")
    cfg = read_config(directory)
    if expected_config is not None:
        diff = config_diff(expected_config, cfg)
        if diff:
            raise CheckpointMismatchError(f"checkpoint {directory}", config=diff)
    ema = use_ema and (directory / EMA_WEIGHTS).is_file()
    state = read_tensors(directory / (EMA_WEIGHTS if ema else WEIGHTS))
    with torch.device("meta"):
        model = VTLAModel(cfg)
    require_matching_state(f"checkpoint {directory}", model.state_dict(), state)
    saved_dtype = next(iter(state.values())).dtype if state else torch.float32
    model = VTLAModel(cfg).to(dtype=saved_dtype)
    model.load_state_dict(state)
    model = model.to(device=device, dtype=dtype or saved_dtype).eval()
    tokenizer = load_tokenizer(directory)
    check_tokenizer(tokenizer, cfg)
    return Checkpoint(model, NormStats.load(directory), tokenizer, ema)


def load_ema_state(directory: str | Path) -> dict[str, torch.Tensor] | None:
    """A checkpoint's EMA state dict, or None when it has none."""
    path = Path(directory) / EMA_WEIGHTS
    return read_tensors(path) if path.is_file() else None


def _cpu(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().to("cpu").contiguous() for k, v in state.items()}


def check_tokenizer(tokenizer: Tokenizer, cfg: ModelConfig) -> None:
    """The tokenizer's ids must fit the model's embedding table."""
    if tokenizer.vocab_size > cfg.vocab_size:
        raise CheckpointMismatchError(
            "tokenizer", config=[f"vocab_size (tokenizer {tokenizer.vocab_size} > model "
                                 f"{cfg.vocab_size})"])


def default_checkpoint() -> Path:
    """The shipped policy checkpoint (config/policies/default); FileNotFoundError if absent."""
    path = config_dir() / "policies" / "default"
    if not (path / WEIGHTS).is_file():
        raise FileNotFoundError(f"no shipped checkpoint in {path}: give 'checkpoint' (a "
                                "star-train checkpoint directory)")
    return path


def ship_checkpoint(source: str | Path, target: str | Path, readme: str) -> Path:
    """Copy a training checkpoint for shipping: the EMA weights (else the raw ones) as its only
    weights, config, statistics, tokenizer and training record, and a README saying how it was
    made; no other tensors (the optimizer's state is twice the model's size)."""
    source, target = Path(source), Path(target)
    weights = source / (EMA_WEIGHTS if (source / EMA_WEIGHTS).is_file() else WEIGHTS)
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    shutil.copyfile(weights, target / WEIGHTS)
    for path in source.iterdir():
        if path.is_file() and path.suffix != ".safetensors":
            shutil.copyfile(path, target / path.name)
    (target / "README.md").write_text(readme, encoding="utf-8")
    return target
