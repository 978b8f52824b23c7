"""Training recipes: config/training/<name>.yaml (or any YAML path), strict like the model config.

A recipe names the model (preset, ablation, overrides), the batch, the optimizer (AdamW), the
learning-rate schedule (linear warmup, cosine decay to ``final_lr``) and the run (steps, seed,
bf16 autocast, logging and checkpoint periods). Unknown keys are errors.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from star_msgs_py.paths import config_path

from ..model.config import ConfigError, ModelConfig, load_config


@dataclass(frozen=True)
class ModelSection:
    """Which model to train: a preset of config/model/, an ablation overlay, extra overrides."""

    preset: str = "tiny"
    ablation: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    sentencepiece_model: str | None = None   # PaliGemma's tokenizer file; None: the built-in one

    def build(self) -> ModelConfig:
        return load_config(self.preset, ablation=self.ablation, overrides=self.overrides or None)


@dataclass(frozen=True)
class DataSection:
    batch_size: int = 8
    num_workers: int = 0          # DataLoader worker processes (0: load in the training process)
    normalization: str = "quantile"   # or mean_std (model.normalization)
    action_stats: str = "pooled"  # or per_step: each chunk step normalized by its own spread
    augment: bool = True          # openpi's camera augmentation (training/augment.py), seeded


@dataclass(frozen=True)
class OptimizerSection:
    """AdamW with global-norm gradient clipping (openpi's pi0.5 defaults: betas 0.9/0.95)."""

    lr: float = 2.5e-5           # peak learning rate, reached at the end of warmup
    betas: tuple[float, float] = (0.9, 0.95)
    eps: float = 1e-8
    weight_decay: float = 1e-10
    grad_clip_norm: float = 1.0   # 0 disables clipping
    ema_decay: float | None = 0.99   # weight EMA kept and used for inference (openpi's 0.99); null: none


@dataclass(frozen=True)
class ScheduleSection:
    """Linear warmup from ``warmup_start_factor * lr`` to ``lr``, then cosine decay to ``final_lr``
    at ``decay_steps`` (held there after); ``decay_steps`` 0 means the run's ``steps``."""

    warmup_steps: int = 1000
    warmup_start_factor: float = 0.0
    decay_steps: int = 0
    final_lr: float = 2.5e-6


@dataclass(frozen=True)
class RunSection:
    steps: int = 30_000
    seed: int = 0
    bf16: bool = False            # torch.autocast(bfloat16) for forward and loss; weights stay fp32
    log_every: int = 10
    save_every: int = 1000
    keep_last: int = 3            # checkpoints kept on disk (the final one is always kept); 0 = all
    device: str = "cpu"
    num_threads: int = 0          # torch intra-op threads; 0 = torch's default
    parallel: str = "ddp"         # under torchrun: ddp or fsdp (training/distributed.py)


@dataclass(frozen=True)
class TrainConfig:
    name: str
    model: ModelSection = field(default_factory=ModelSection)
    data: DataSection = field(default_factory=DataSection)
    optimizer: OptimizerSection = field(default_factory=OptimizerSection)
    schedule: ScheduleSection = field(default_factory=ScheduleSection)
    run: RunSection = field(default_factory=RunSection)

    def validate(self) -> "TrainConfig":
        problems = []
        if self.data.batch_size < 1:
            problems.append("data.batch_size must be >= 1")
        if self.data.num_workers < 0:
            problems.append("data.num_workers must be >= 0")
        if self.data.normalization not in ("quantile", "mean_std"):
            problems.append("data.normalization must be quantile or mean_std")
        if self.data.action_stats not in ("pooled", "per_step"):
            problems.append("data.action_stats must be pooled or per_step")
        if self.optimizer.lr <= 0 or self.schedule.final_lr < 0:
            problems.append("optimizer.lr must be > 0 and schedule.final_lr >= 0")
        if len(self.optimizer.betas) != 2 or not all(0 <= b < 1 for b in self.optimizer.betas):
            problems.append("optimizer.betas must be two numbers in [0, 1)")
        if self.optimizer.ema_decay is not None and not 0 < self.optimizer.ema_decay < 1:
            problems.append("optimizer.ema_decay must lie in (0, 1) or be null")
        if self.optimizer.grad_clip_norm < 0:
            problems.append("optimizer.grad_clip_norm must be >= 0")
        if self.schedule.warmup_steps < 0 or self.schedule.decay_steps < 0:
            problems.append("schedule steps must be >= 0")
        if self.run.parallel not in ("ddp", "fsdp"):
            problems.append("run.parallel must be ddp or fsdp")
        if self.run.steps < 1 or self.run.log_every < 1 or self.run.save_every < 1:
            problems.append("run.steps, run.log_every and run.save_every must be >= 1")
        if problems:
            raise ConfigError(f"training config {self.name!r}: " + "; ".join(problems))
        self.model.build()            # the model config must load too
        return self

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        sections = {"model": ModelSection, "data": DataSection, "optimizer": OptimizerSection,
                    "schedule": ScheduleSection, "run": RunSection}
        _reject_unknown(data, {f.name for f in dataclasses.fields(cls)}, "")
        kwargs: dict[str, Any] = {"name": str(data.get("name", "training"))}
        for key, section in sections.items():
            values = dict(data.get(key) or {})
            _reject_unknown(values, {f.name for f in dataclasses.fields(section)}, f"{key}.")
            if "betas" in values:
                values["betas"] = tuple(values["betas"])
            kwargs[key] = section(**values)
        return cls(**kwargs).validate()

    def with_overrides(self, **run: Any) -> "TrainConfig":
        """A copy with some ``run`` fields replaced (None values are ignored)."""
        changes = {k: v for k, v in run.items() if v is not None}
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **changes)).validate()


def load_train_config(name_or_path: str | Path) -> TrainConfig:
    """A recipe by name (config/training/<name>.yaml) or by path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = config_path("training", f"{name_or_path}.yaml")
    with open(path, encoding="utf-8") as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    data.setdefault("name", path.stem)
    try:
        return TrainConfig.from_dict(data)
    except ConfigError as exc:                  # name the file the bad key is in
        raise ConfigError(f"{path}: {exc}") from exc


def _reject_unknown(data: dict, known: set[str], where: str) -> None:
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"unknown training config keys: {[where + k for k in unknown]}")


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
