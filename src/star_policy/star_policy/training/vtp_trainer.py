"""Stage 0 of the STAR recipe: visual-tactile joint pretraining (VTP) of the tactile encoder.

``star-train --stage vtp`` trains :class:`~star_policy.model.vtp.VTPModel` (the MAE of
docs/model.md, sized by config/model/vtp.yaml for the recipe's ``model.preset``) on the dataset's
(wrist image, tactile image) pairs with touch (vtp_data.py), with the policy trainer's loop:
AdamW, warmup + cosine, clipping, optional bf16 autocast, seeded (step s: its batch from the
per-epoch permutation, its random masks from (seed, s)) and exactly resumable, metrics.jsonl,
TensorBoard, a loss-curve PNG and a progress bar.

::

    <run>/checkpoints/<step>/vtp.safetensors          the whole VTP model (to resume)
                             tactile_encoder.safetensors   what tactile.vtp_checkpoint loads
                             train_state.{safetensors,json}
    <run>/tactile_encoder.safetensors                  the newest checkpoint's encoder

One process only (the policy trainer is the one that runs under torchrun). The recipe uses the
policy recipe's file format (config.py); ``model.ablation``, ``data.normalization``,
``data.augment``, ``optimizer.ema_decay`` and ``run.parallel`` have no meaning here.
"""
from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import torch
import yaml
from safetensors.torch import save_file
from tqdm import tqdm

from ..model.checkpoint import read_tensors
from ..model.config import ConfigError
from ..model.vtp import VTPModel, load_vtp_config
from .checkpoints import latest_checkpoint, load_training_state, write_step_checkpoint
from .config import TrainConfig
from .data import StepBatchSampler
from .plots import LOSS_CURVE_FILE, plot_loss_curves
from .trainer import (CONFIG_FILE, METRICS_FILE, TENSORBOARD_DIR, TrainResult, _one_thread,
                      _tensorboard, _window_means, learning_rate, step_generator, write_record)
from .vtp_data import VTPPairDataset

VTP_WEIGHTS = "vtp.safetensors"
ENCODER_FILE = "tactile_encoder.safetensors"


class VTPTrainer:
    """Pretrains the tactile encoder on one dataset directory into a run directory."""

    def __init__(self, config: TrainConfig, dataset_dir: str | Path, run_dir: str | Path, *,
                 resume: bool = False, progress: bool = False,
                 log: Callable[[str], None] = print):
        if int(os.environ.get("WORLD_SIZE", "1")) > 1:
            raise ValueError("--stage vtp runs in one process (not under torchrun with "
                             "several processes)")
        if config.model.ablation is not None:
            raise ConfigError(f"VTP recipe {config.name!r}: model.ablation has no meaning for VTP")
        self.config, self.run_dir, self.log, self.progress = config, Path(run_dir), log, progress
        self.dataset_dir = Path(dataset_dir)
        run = config.run
        if run.num_threads:
            torch.set_num_threads(run.num_threads)
        self.vtp_config = load_vtp_config(config.model.preset, **config.model.overrides)
        torch.manual_seed(run.seed)
        self.model = VTPModel(self.vtp_config).to(run.device)
        o = config.optimizer
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=o.lr, betas=o.betas,
                                           eps=o.eps, weight_decay=o.weight_decay)
        self.start_step = 0
        if resume:
            self._resume()
        self.dataset = VTPPairDataset(self.dataset_dir, self.vtp_config.tactile.image_size)

    def _resume(self) -> None:
        latest = latest_checkpoint(self.run_dir)
        if latest is None:
            self.log(f"[vtp] no checkpoint in {self.run_dir} to resume from: starting at step 0")
            return
        self.model.load_state_dict(read_tensors(latest / VTP_WEIGHTS))
        self.start_step = int(load_training_state(latest, self.optimizer)["step"])
        self.log(f"[vtp] resumed from {latest} at step {self.start_step}")

    def train_step(self, step: int, wrist: torch.Tensor, tactile: torch.Tensor
                   ) -> dict[str, float]:
        c, model = self.config, self.model
        lr = learning_rate(step, c.optimizer, c.schedule, c.run.steps)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        device = next(model.parameters()).device
        masks = step_generator(c.run.seed, step, 2, device)
        with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=c.run.bf16):
            losses = model.compute_loss(wrist.to(device), tactile.to(device), generator=masks)
        self.optimizer.zero_grad(set_to_none=True)
        losses["loss"].backward()
        clip = c.optimizer.grad_clip_norm
        norm = torch.nn.utils.clip_grad_norm_(model.parameters(), clip if clip > 0 else math.inf)
        if not torch.isfinite(norm):
            raise FloatingPointError(f"VTP step {step}: gradient norm is {float(norm)}")
        self.optimizer.step()
        return {"lr": lr, "grad_norm": float(norm),
                **{k: float(v.detach()) for k, v in losses.items()}}

    def run(self, steps: int | None = None, time_budget_s: float | None = None) -> TrainResult:
        """Train until step ``steps`` (default ``run.steps``) or until ``time_budget_s`` is used
        up; a checkpoint (and ``<run>/tactile_encoder.safetensors``) is written at the end."""
        c = self.config
        steps = c.run.steps if steps is None else steps
        deadline = math.inf if time_budget_s is None else time.monotonic() + time_budget_s
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / CONFIG_FILE).write_text(yaml.safe_dump(c.to_dict(), sort_keys=False),
                                                encoding="utf-8")
        params = sum(p.numel() for p in self.model.parameters()) / 1e6
        self.log(f"[vtp] {c.name}: VTP for preset {c.model.preset} ({params:.2f} M parameters), "
                 f"{len(self.dataset)} (wrist, tactile) pairs with touch of "
                 f"{self.dataset.frames} hand-frames in {len(self.dataset.paths)} episodes, "
                 f"batch {c.data.batch_size}, steps {self.start_step} -> {steps}")
        self.model.train()
        sampler = StepBatchSampler(len(self.dataset), c.data.batch_size, c.run.seed, steps,
                                   self.start_step)
        workers = c.data.num_workers
        loader = torch.utils.data.DataLoader(self.dataset, batch_sampler=sampler,
                                             num_workers=workers,
                                             worker_init_fn=_one_thread if workers else None)
        history, window, checkpoint = [], [], latest_checkpoint(self.run_dir)
        tic = time.perf_counter()
        board = _tensorboard(self.run_dir / TENSORBOARD_DIR)
        bar = tqdm(total=steps, initial=self.start_step, desc=f"[vtp] {c.name}", unit="step",
                   disable=not self.progress, dynamic_ncols=True)
        with open(self.run_dir / METRICS_FILE, "a", encoding="utf-8") as metrics, board, bar:
            for step, (wrist, tactile) in enumerate(loader, start=self.start_step):
                window.append(self.train_step(step, wrist, tactile))
                done = step + 1
                out_of_time = time.monotonic() > deadline
                if out_of_time:
                    steps = done
                if done % c.run.log_every == 0 or done == steps:
                    record = {"step": done, **_window_means(window),
                              "s_per_step": (time.perf_counter() - tic) / len(window)}
                    history.append(record)
                    write_record(record, metrics, board, bar,
                                 self.log if not self.progress else None, "[vtp]")
                    window, tic = [], time.perf_counter()
                bar.update(1)
                if done % c.run.save_every == 0 or done == steps:
                    checkpoint = self.save(done)
                if out_of_time:
                    self.log(f"[vtp] time budget of {time_budget_s:g} s used up at step {done}")
                    break
        if checkpoint is None:
            checkpoint = self.save(max(steps, self.start_step))
        plot_loss_curves(self.run_dir / METRICS_FILE, self.run_dir / LOSS_CURVE_FILE)
        self.log(f"[vtp] tactile encoder {self.run_dir / ENCODER_FILE} "
                 f"(tactile.vtp_checkpoint of a {c.model.preset} policy)")
        return TrainResult(max(steps, self.start_step), checkpoint, history)

    def save(self, step: int) -> Path:
        def write(directory: Path) -> None:
            state = {k: v.detach().cpu().contiguous() for k, v in self.model.state_dict().items()}
            save_file(state, str(directory / VTP_WEIGHTS), metadata={"format": "star-vtp"})
            self.model.save_tactile_encoder(directory / ENCODER_FILE)

        info = {"train_config": self.config.to_dict(), "dataset": str(self.dataset_dir),
                "stage": "vtp", "pairs": len(self.dataset)}
        path = write_step_checkpoint(self.run_dir, step, write, self.optimizer, info,
                                     self.config.run.keep_last)
        tmp = self.run_dir / f".{ENCODER_FILE}.tmp"
        shutil.copyfile(path / ENCODER_FILE, tmp)
        os.replace(tmp, self.run_dir / ENCODER_FILE)
        self.log(f"[vtp] checkpoint {path}")
        return path
