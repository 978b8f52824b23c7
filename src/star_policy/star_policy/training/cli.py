"""``star-train`` (``ros2 run star_policy train``): train the VTLA model on an exported dataset.

::

    star-train --dataset out/dataset --output runs/tiny --config tiny [--steps N] [--resume]
    star-train --dataset out/task --output runs/post --config tiny --init-from runs/tiny/checkpoints/last
    star-train --stage vtp --dataset out/dataset --output runs/vtp_cpu --config vtp_cpu

The recipe is config/training/<config>.yaml (or a YAML path); flags override its ``run``
section. Checkpoints land in ``<output>/checkpoints/<step>/`` (``last`` links the newest), in
the format ``star-infer`` loads; ``<output>/metrics.jsonl`` logs every ``run.log_every`` steps.
``--init-from`` starts stage 2 (task post-training) from a stage-1 checkpoint's weights with a
fresh optimizer and schedule; ``--norm-stats`` picks whose normalization statistics it uses.
``--stage vtp`` pretrains the tactile encoder instead (vtp_trainer.py) and writes
``<output>/tactile_encoder.safetensors``, the file a policy recipe's ``tactile.vtp_checkpoint``
names (``--vtp-checkpoint`` overrides it).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from star_msgs_py.cli import cli_main

from .checkpoints import CHECKPOINTS_DIR
from .config import TrainConfig, load_train_config
from .trainer import METRICS_FILE, NORM_STATS_CHOICES, Trainer


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="star-train", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", required=True, help="dataset directory made by star-export")
    parser.add_argument("--output", required=True, help="run directory (checkpoints, metrics)")
    parser.add_argument("--config", default="tiny",
                        help="recipe name in config/training/ or a YAML path (default: tiny)")
    parser.add_argument("--steps", type=int, help="train until this step (run.steps)")
    parser.add_argument("--seed", type=int, help="run.seed")
    parser.add_argument("--bf16", action=argparse.BooleanOptionalAction, default=None,
                        help="bfloat16 autocast (run.bf16)")
    parser.add_argument("--save-every", type=int, help="run.save_every")
    parser.add_argument("--device", help="run.device, e.g. cpu or cuda")
    parser.add_argument("--time-budget", type=float, metavar="SECONDS",
                        help="stop (and checkpoint) after the step that uses up this much time")
    parser.add_argument("--resume", action="store_true",
                        help="continue from <output>/checkpoints/last (same recipe and model)")
    parser.add_argument("--stage", choices=("policy", "vtp"), default="policy",
                        help="policy: the VTLA model (default); vtp: visual-tactile pretraining "
                             "of the tactile encoder (recipes vtp_*)")
    parser.add_argument("--vtp-checkpoint", metavar="FILE",
                        help="the VTP tactile encoder the policy starts from "
                             "(model tactile.vtp_checkpoint; a --stage vtp run's "
                             "tactile_encoder.safetensors)")
    parser.add_argument("--init-from", metavar="CKPT",
                        help="stage 2: start from this checkpoint's weights, with a fresh "
                             "optimizer and schedule (unlike --resume)")
    parser.add_argument("--norm-stats", choices=NORM_STATS_CHOICES, default="dataset",
                        help="with --init-from: recompute the statistics on --dataset (default, "
                             "openpi's practice) or keep the checkpoint's")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="a progress bar with the ETA on stderr (default: on)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the checkpoints and metrics of an earlier run in --output")
    return parser


def prepare_run_dir(output: Path, *, resume: bool, overwrite: bool) -> None:
    """Refuse to train over an earlier run's checkpoints unless resuming it or told to replace
    them; ``overwrite`` deletes only what star-train writes (checkpoints/, metrics.jsonl)."""
    if resume and overwrite:
        raise ValueError("--resume continues the run in --output, --overwrite replaces it: "
                         "give one")
    checkpoints = output / CHECKPOINTS_DIR
    if resume or not checkpoints.exists():
        return
    if not overwrite:
        raise ValueError(f"{output} holds the checkpoints of an earlier run: --resume to "
                         f"continue it, --overwrite to replace it, or another --output")
    shutil.rmtree(checkpoints)
    (output / METRICS_FILE).unlink(missing_ok=True)


def with_vtp_checkpoint(config: TrainConfig, path: str) -> TrainConfig:
    """The recipe with ``tactile.vtp_checkpoint`` set to ``path`` in its model overrides."""
    overrides = dict(config.model.overrides)
    overrides["tactile"] = {**overrides.get("tactile", {}), "vtp_checkpoint": str(path)}
    return dataclasses.replace(config, model=dataclasses.replace(
        config.model, overrides=overrides)).validate()


@cli_main("star-train")
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    config = load_train_config(args.config).with_overrides(
        steps=args.steps, seed=args.seed, bf16=args.bf16, save_every=args.save_every,
        device=args.device)
    if args.stage == "vtp" and (args.init_from or args.vtp_checkpoint):
        raise ValueError("--init-from and --vtp-checkpoint are for --stage policy")
    if args.vtp_checkpoint:
        config = with_vtp_checkpoint(config, args.vtp_checkpoint)
    prepare_run_dir(Path(args.output), resume=args.resume, overwrite=args.overwrite)
    if args.stage == "vtp":
        from .vtp_trainer import VTPTrainer
        trainer = VTPTrainer(config, args.dataset, args.output, resume=args.resume,
                             progress=args.progress)
    else:
        trainer = Trainer(config, args.dataset, args.output, resume=args.resume,
                          init_from=args.init_from, norm_stats=args.norm_stats,
                          progress=args.progress)
    result = trainer.run(time_budget_s=args.time_budget)
    if torch.distributed.is_initialized():             # under torchrun (training/distributed.py)
        torch.distributed.destroy_process_group()
        if int(os.environ.get("RANK", "0")) != 0:
            return 0
    last = result.history[-1] if result.history else {}
    print(f"[train] done at step {result.steps}: loss {last.get('loss', float('nan')):.4g}; "
          f"checkpoint {result.checkpoint}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
