"""The training loop: AdamW, linear warmup + cosine decay, global-norm gradient clipping,
optional bf16 autocast, openpi's camera augmentation, a weight EMA, seeded and exactly resumable.

Determinism: the model is initialised from ``run.seed``; step s trains on the batch
``StepBatchSampler`` assigns to s, with flow noise and times drawn from a generator seeded with
(seed, s), and its images augmented from (seed, s) too. Nothing depends on how many steps ran before in this process, so a run resumed from
its checkpoint at step k continues exactly as the uninterrupted run would (tested).

Two stages (paper appendix): stage 1 trains on the multi-task data; stage 2 post-trains on one
task's demonstrations from a stage-1 checkpoint (``init_from``): its weights (the EMA's when the
checkpoint has them, as inference uses), with a fresh optimizer and schedule from step 0, and normalization
statistics recomputed on the new dataset (``norm_stats="dataset"``, what openpi, whose
pipeline the paper trains with, does for every training set) or kept from the checkpoint
(``"checkpoint"``). ``resume`` continues a run's own last checkpoint instead; with both, a run
that already has a checkpoint resumes it and one without starts from ``init_from``.

What a run writes besides checkpoints: ``metrics.jsonl`` and TensorBoard event files
(``tensorboard/``) every ``run.log_every`` steps, ``loss_curve.png`` at the end (plots.py), and
with ``progress`` a progress bar with the ETA on stderr.
"""
from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from star_teleop.dataset.reader import dataset_tasks

from ..model.checkpoint import load_checkpoint, load_ema_state
from ..model.config import config_diff
from ..model.errors import CheckpointMismatchError
from ..model.flow import sample_time
from ..model.normalization import NormStats
from ..model.tokenizer import make_tokenizer
from ..model.vtla import VTLAModel
from .augment import ImageAugmenter
from .checkpoints import (checkpoint_dir, latest_checkpoint, load_training_state,
                          save_training_checkpoint)
from .config import OptimizerSection, ScheduleSection, TrainConfig
from .data import ChunkDataset, StepBatchSampler, TrainingBatch, collate, dataset_norm_stats
from .distributed import Distributed
from .ema import WeightEMA
from .grad_share import LossGradients
from .plots import LOSS_CURVE_FILE, plot_loss_curves

NORM_STATS_CHOICES = ("dataset", "checkpoint")
# Keys that only say how a fresh model is initialised; a stage-1 checkpoint may differ in them.
INIT_ONLY_KEYS = ("recipe.vtp_init", "tactile.vtp_checkpoint")
METRICS_FILE = "metrics.jsonl"
CONFIG_FILE = "train_config.yaml"
TENSORBOARD_DIR = "tensorboard"


def learning_rate(step: int, opt: OptimizerSection, sched: ScheduleSection, steps: int) -> float:
    """Linear warmup to ``opt.lr`` over ``warmup_steps``, then cosine decay to ``final_lr``."""
    warmup = sched.warmup_steps
    if step < warmup:
        start = opt.lr * sched.warmup_start_factor
        return start + (opt.lr - start) * (step + 1) / warmup
    decay = max((sched.decay_steps or steps) - warmup, 1)
    progress = min((step - warmup) / decay, 1.0)
    return sched.final_lr + (opt.lr - sched.final_lr) * 0.5 * (1.0 + math.cos(math.pi * progress))


def step_generator(seed: int, step: int, stream: int,
                   device: torch.device | str = "cpu") -> torch.Generator:
    """A generator seeded from (seed, step, stream) alone (stream 1: image augmentation,
    2: VTP masks)."""
    state = np.random.SeedSequence([seed, step, stream]).generate_state(1)[0]
    return torch.Generator(device=device).manual_seed(int(state))


def step_noise(model: VTLAModel, batch: int, seed: int, step: int
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """Flow noise (B, H, 64) and times (B,) of training step ``step``, from (seed, step) alone."""
    cfg = model.cfg
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(np.random.SeedSequence([seed, step]).generate_state(1)[0]))
        noise = torch.randn(batch, cfg.action_horizon, cfg.action_dim)
        tau = sample_time(batch, cfg.flow)
    return noise.to(model.device), tau.to(model.device)


@dataclass
class TrainResult:
    steps: int                                  # the step count reached
    checkpoint: Path                            # the last checkpoint written
    history: list[dict] = field(default_factory=list)   # one logged record per log period


class Trainer:
    """Trains a VTLA model on one dataset directory into a run directory."""

    def __init__(self, config: TrainConfig, dataset_dir: str | Path, run_dir: str | Path, *,
                 resume: bool = False, init_from: str | Path | None = None,
                 norm_stats: str = "dataset", progress: bool = False,
                 log: Callable[[str], None] = print):
        if norm_stats not in NORM_STATS_CHOICES:
            raise ValueError(f"norm_stats must be one of {NORM_STATS_CHOICES}, got {norm_stats!r}")
        run = config.run
        self.dist = Distributed.from_env(run.device)
        self.config, self.run_dir = config, Path(run_dir)
        self.log = log if self.dist.is_main else (lambda _: None)
        self.progress = progress and self.dist.is_main
        self.init_from = None if init_from is None else Path(init_from)
        self.dataset_dir = Path(dataset_dir)
        self.local_batch = self.dist.local_batch(config.data.batch_size)
        self.fsdp = self.dist.enabled and run.parallel == "fsdp"
        if self.fsdp and resume:
            raise ValueError("--resume is not supported under FSDP (its checkpoints hold the "
                             "gathered model, not the sharded optimizer state); use --init-from")
        if run.num_threads:
            torch.set_num_threads(run.num_threads)
        model_cfg = config.model.build()
        torch.manual_seed(run.seed)
        self.model = VTLAModel(model_cfg).to(self.dist.device)
        self.tokenizer = make_tokenizer(config.model.sentencepiece_model, model_cfg.state_bins)
        if self.init_from is None:
            self.model.initialize_for_training(self.tokenizer.state_bin_ids)
        self.norm_stats = dataset_norm_stats(self.dataset_dir, config.data.normalization,
                                             config.data.action_stats)
        self.start_step = 0
        o = config.optimizer
        self.ema: WeightEMA | None = None
        latest = self._resume(model_cfg) if resume else None
        if self.init_from is not None and latest is None:
            self._initialize_from(model_cfg, keep_stats=norm_stats == "checkpoint")
        if o.ema_decay is not None and self.ema is None and not self.fsdp:
            self.ema = WeightEMA(self.model, o.ema_decay)          # starts at the initial weights
        if self.fsdp and o.ema_decay is not None:
            self.log("[train] no weight EMA under FSDP (its parameters are sharded)")
        self.engine = self.dist.wrap(self.model, run.parallel)
        if self.fsdp:
            local = sum(p.to_local().numel() for p in self.model.parameters())
            self.log(f"[train] FSDP over {self.dist.world} processes: rank 0 holds {local} of "
                     f"{self.model.num_parameters()} parameters")
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=o.lr, betas=o.betas,
                                           eps=o.eps, weight_decay=o.weight_decay)
        if latest is not None:
            self.start_step = int(load_training_state(latest, self.optimizer)["step"])
            self.log(f"[train] resumed from {latest} at step {self.start_step}")
        self.gradients = LossGradients(self.model, model_cfg.recipe.future_tactile_weight)
        self.augmenter = ImageAugmenter(model_cfg.vision.cameras) if config.data.augment else None
        self.dataset = ChunkDataset(self.dataset_dir, model_cfg, self.tokenizer, self.norm_stats)

    def _initialize_from(self, model_cfg, keep_stats: bool) -> None:
        """Stage 2: the weights of checkpoint ``init_from``, step 0, this run's fresh optimizer."""
        ckpt = load_checkpoint(self.init_from, device=self.dist.device)
        diff = [d for d in config_diff(model_cfg, ckpt.model.cfg)
                if not d.startswith(INIT_ONLY_KEYS)]
        if diff:
            raise CheckpointMismatchError(f"--init-from checkpoint {self.init_from}", config=diff)
        self.model.load_state_dict(ckpt.model.state_dict())
        if keep_stats:
            self.norm_stats = ckpt.norm_stats
        self.log(f"[train] initialised from {self.init_from} ({'EMA' if ckpt.ema else 'raw'} "
                 f"weights, normalization statistics of the "
                 f"{'checkpoint' if keep_stats else 'dataset'}); fresh optimizer, step 0")

    def _resume(self, model_cfg) -> Path | None:
        """Load the weights (and EMA) of the run's last checkpoint; its path, or None."""
        latest = latest_checkpoint(self.run_dir)
        if latest is None:
            self.log(f"[train] no checkpoint in {self.run_dir} to resume from: starting at step 0")
            return None
        ckpt = load_checkpoint(latest, expected_config=model_cfg, device=self.dist.device,
                               use_ema=False)
        self.model.load_state_dict(ckpt.model.state_dict())
        ema_state, decay = load_ema_state(latest), self.config.optimizer.ema_decay
        if decay is not None:
            self.ema = WeightEMA(self.model, decay)
            if ema_state is None:
                self.log("[train] the checkpoint has no weight EMA; it restarts from its weights")
            else:
                self.ema.load(ema_state)
        if not _same_stats(ckpt.norm_stats, self.norm_stats):
            self.log("[train] the dataset's normalization statistics changed since the "
                     "checkpoint; keeping the checkpoint's")
        self.norm_stats = ckpt.norm_stats
        return latest

    def _loader(self, steps: int) -> torch.utils.data.DataLoader:
        c = self.config
        sampler = StepBatchSampler(len(self.dataset), c.data.batch_size, c.run.seed, steps,
                                   self.start_step, rank=self.dist.rank, world=self.dist.world)
        workers = c.data.num_workers
        return torch.utils.data.DataLoader(
            self.dataset, batch_sampler=sampler, collate_fn=collate, num_workers=workers,
            worker_init_fn=_one_thread if workers else None, persistent_workers=False)

    def train_step(self, step: int, batch: TrainingBatch, measure: bool = False
                   ) -> dict[str, float]:
        """One optimizer step; ``measure`` adds each loss's gradient on the shared parameters
        (grad_share.py) to the returned metrics."""
        c, model, d = self.config, self.model, self.dist
        device = d.device
        lr = learning_rate(step, c.optimizer, c.schedule, c.run.steps)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        total = batch.batch_size * d.world                 # the global batch (distributed.py)
        noise, tau = step_noise(model, total, c.run.seed, step)
        noise, tau = d.shard(noise), d.shard(tau)
        obs = batch.observation.to(device)
        if self.augmenter is not None:
            obs.images = self.augmenter(obs.images, step_generator(c.run.seed, step, 1),
                                        first=d.rank * batch.batch_size, total=total)
        valid_steps = touched_patches = None
        if d.enabled:                  # the global batch's counts, so the losses are its means
            valid_steps = max(d.sum(float(batch.action_valid.sum())), 1.0) / d.world
            if model.future_tactile is not None:
                touched_patches = max(d.sum(float(model.predicting_patches(obs))), 1.0) / d.world
        measure = measure and not self.fsdp
        split = d.enabled and measure                       # local two-part backward, then mean
        with self.engine.no_sync() if split else contextlib.nullcontext():
            with torch.autocast(device_type=device.type, dtype=torch.bfloat16,
                                enabled=c.run.bf16):
                losses = self.engine(obs, batch.actions.to(device),
                                     batch.future_forces.to(device), noise=noise, tau=tau,
                                     action_valid=batch.action_valid.to(device),
                                     valid_steps=valid_steps, touched_patches=touched_patches)
            self.optimizer.zero_grad(set_to_none=True)
            shares = self.gradients.backward(losses, measure)
        if split:
            d.average_gradients(model)
        clip = c.optimizer.grad_clip_norm
        norm = torch.nn.utils.clip_grad_norm_(model.parameters(), clip if clip > 0 else math.inf)
        if hasattr(norm, "full_tensor"):                   # FSDP: a DTensor
            norm = norm.full_tensor()
        if not torch.isfinite(norm):
            raise FloatingPointError(f"step {step}: gradient norm is {float(norm)}; "
                                     f"losses {({k: float(v) for k, v in losses.items()})}")
        self.optimizer.step()
        if self.ema is not None:
            self.ema.update(model)
        return {"lr": lr, "grad_norm": float(norm),
                **{k: float(v.detach()) for k, v in losses.items()}, **shares}

    def run(self, steps: int | None = None, time_budget_s: float | None = None) -> TrainResult:
        """Train until step ``steps`` (default: the recipe's ``run.steps``), or stop after the
        step that exhausts ``time_budget_s`` of wall time (the schedule stays that of
        ``run.steps``); a checkpoint is written at the end either way."""
        c, d = self.config, self.dist
        main = d.is_main
        steps = c.run.steps if steps is None else steps
        deadline = math.inf if time_budget_s is None else time.monotonic() + time_budget_s
        if main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            (self.run_dir / CONFIG_FILE).write_text(yaml.safe_dump(c.to_dict(), sort_keys=False),
                                                    encoding="utf-8")
        engine = f", {d.world} processes ({c.run.parallel})" if d.enabled else ""
        self.log(f"[train] {c.name}: model {self.model.cfg.name} "
                 f"({self.model.num_parameters() / 1e6:.2f} M parameters), {len(self.dataset)} "
                 f"frames in {len(self.dataset.paths)} episodes, batch {c.data.batch_size}"
                 f"{engine}, steps {self.start_step} -> {steps}, bf16 {c.run.bf16}")
        self.model.train()
        history: list[dict] = []
        window: list[dict] = []
        checkpoint = latest_checkpoint(self.run_dir)
        data_time = 0.0
        tic = wait = time.perf_counter()
        board = _tensorboard(self.run_dir / TENSORBOARD_DIR) if main else _Discard()
        bar = tqdm(total=steps, initial=self.start_step, desc=f"[train] {c.name}", unit="step",
                   disable=not self.progress, dynamic_ncols=True)
        metrics_file = (open(self.run_dir / METRICS_FILE, "a", encoding="utf-8") if main
                        else _Discard())
        with metrics_file as metrics, board, bar:
            for step, batch in enumerate(self._loader(steps), start=self.start_step):
                data_time += time.perf_counter() - wait
                done = step + 1
                log_now = done % c.run.log_every == 0 or done == steps
                window.append(self.train_step(step, batch, measure=log_now))
                out_of_time = time.monotonic() > deadline
                if math.isfinite(deadline) and d.enabled:    # every rank stops at the same step
                    out_of_time = d.sum(float(out_of_time)) > 0
                if out_of_time:
                    steps = done
                if log_now or out_of_time:
                    elapsed = time.perf_counter() - tic
                    record = {"step": done, **d.mean_metrics(
                        {**_window_means(window), "s_per_step": elapsed / len(window),
                         "data_fraction": data_time / max(elapsed, 1e-9)})}
                    history.append(record)
                    write_record(record, metrics, board, bar,
                                 self.log if not self.progress else None, "[train]")
                    window, data_time, tic = [], 0.0, time.perf_counter()
                bar.update(1)
                if done % c.run.save_every == 0 or done == steps:
                    checkpoint = self.save(done)
                if out_of_time:
                    self.log(f"[train] time budget of {time_budget_s:g} s used up at step {done}")
                    break
                wait = time.perf_counter()
        final = max(steps, self.start_step)
        if checkpoint is None:
            checkpoint = self.save(final)
        if main and plot_loss_curves(self.run_dir / METRICS_FILE, self.run_dir / LOSS_CURVE_FILE):
            self.log(f"[train] loss curves {self.run_dir / LOSS_CURVE_FILE}")
        return TrainResult(final, checkpoint, history)

    def save(self, step: int) -> Path:
        """Write checkpoint ``step`` (rank 0; under FSDP every rank joins gathering the model)."""
        state = None
        if self.fsdp:
            from torch.distributed.checkpoint.state_dict import (StateDictOptions,
                                                                 get_model_state_dict)
            state = get_model_state_dict(self.model, options=StateDictOptions(
                full_state_dict=True, cpu_offload=True))
        if not self.dist.is_main:
            self.dist.barrier()
            return checkpoint_dir(self.run_dir, step)
        info = {"train_config": self.config.to_dict(), "dataset": str(self.dataset_dir),
                "tasks": dataset_tasks(self.dataset_dir),     # star-eval's default --task
                "init_from": None if self.init_from is None else str(self.init_from)}
        path = save_training_checkpoint(self.run_dir, step, self.model, self.norm_stats,
                                        self.tokenizer, None if self.fsdp else self.optimizer,
                                        info, self.config.run.keep_last,
                                        None if self.ema is None else self.ema.state_dict(self.model),
                                        model_state=state)
        self.log(f"[train] checkpoint {path}")
        self.dist.barrier()
        return path


class _Discard:
    """What ranks other than 0 write metrics and TensorBoard scalars to: nothing."""

    def __enter__(self):
        return self

    def __exit__(self, *_):
        return False

    def write(self, *_):
        pass

    flush = add_scalar = write


def _tensorboard(directory: Path):
    """A TensorBoard event writer (torch's SummaryWriter; needs the ``tensorboard`` package)."""
    from torch.utils.tensorboard import SummaryWriter     # imports tensorboard: only when training
    return SummaryWriter(str(directory))


def write_record(record: dict[str, float], metrics, board, bar, log: Callable[[str], None] | None,
                 prefix: str) -> None:
    """One log period's ``record`` (``step`` and metrics) to metrics.jsonl, TensorBoard, the
    progress bar's postfix, and as one text line (to ``log``, or above the bar when None)."""
    metrics.write(json.dumps(record) + "\n")
    metrics.flush()
    step = record["step"]
    for key, value in record.items():
        if key != "step":
            board.add_scalar(key, value, step)
    board.flush()
    bar.set_postfix(loss=f"{record['loss']:.4g}", refresh=False)
    text = f"{prefix} " + " ".join(f"{k} {v:.4g}" for k, v in record.items())
    bar.write(text) if log is None else log(text)


def _window_means(window: list[dict[str, float]]) -> dict[str, float]:
    """Each metric's mean over the steps of a log period that report it."""
    keys = dict.fromkeys(k for w in window for k in w)
    return {k: float(np.mean([w[k] for w in window if k in w])) for k in keys}


def _same_stats(a: NormStats, b: NormStats) -> bool:
    return a.mode == b.mode and all(
        np.array_equal(getattr(x, f), getattr(y, f))
        for x, y in ((a.state, b.state), (a.action, b.action)) for f in ("mean", "std", "q01", "q99"))


def _one_thread(_worker: int) -> None:
    """DataLoader workers decode with one torch thread each; the training process owns the cores."""
    torch.set_num_threads(1)
