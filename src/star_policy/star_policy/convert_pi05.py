"""``star-convert-pi05``: a VTLA checkpoint directory from openpi's / LeRobot's pi0.5 weights.

::

    star-convert-pi05 --input pi05_base/model.safetensors --output ckpt/pi05_star \\
        [--config paper] [--vtp-checkpoint runs/vtp_paper/tactile_encoder.safetensors] \\
        [--tokenizer paligemma_tokenizer.model] [--dtype bfloat16] [--seed 0]

The published tensors fill the image encoder, the token embedding, the VLM backbone, the action
expert and the action / time projections (model/pi05.py says how the conventions are matched);
the tactile parts get the fresh initialisation of ``--seed``, the tactile encoder's ViT the
VTP weights of ``--vtp-checkpoint`` when given (``--init-from`` applies no VTP file: it takes
every weight from the checkpoint). The directory then starts post-training: ``star-train
--config paper --init-from ckpt/pi05_star`` (normalization statistics come from the dataset; the ones written here are
identity). A file that is not pi0.5 in this layout, or whose sizes are not the preset's, fails
with one message naming every missing, unexpected and mis-shaped tensor.
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from star_msgs_py.cli import cli_main

from .model.checkpoint import read_tensors, save_checkpoint
from .model.config import ModelConfig, load_config
from .model.heads import FutureTactileHeads
from .model.normalization import NormStats
from .model.pi05 import convert_state, split_model_keys
from .model.tactile import TactileEncoder, load_vtp_weights
from .model.tokenizer import make_tokenizer
from .model.vtla import VTLAModel

DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}


@dataclass
class Conversion:
    """What a conversion wrote: the directory and the model keys filled / left initialised."""

    directory: Path
    mapped: list[str]
    initialised: list[str]
    mapped_parameters: int
    initialised_parameters: int


def tactile_state(cfg: ModelConfig, seed: int, vtp_checkpoint: str | Path | None = None
                  ) -> dict[str, torch.Tensor]:
    """Freshly initialised tactile parts (VTLAModel's own modules, seeded), under model names;
    the encoder's ViT from a VTP file when given."""
    torch.manual_seed(seed)
    parts: dict[str, torch.nn.Module] = {}
    width = cfg.backbone.width
    if cfg.recipe.use_tactile:
        parts["tactile_encoder"] = TactileEncoder(cfg.tactile, width,
                                                  global_token=cfg.recipe.global_tactile)
        if vtp_checkpoint is not None:
            load_vtp_weights(parts["tactile_encoder"], vtp_checkpoint)
    elif vtp_checkpoint is not None:
        raise ValueError("--vtp-checkpoint given, but the model has no tactile encoder")
    if cfg.recipe.future_steps:
        parts["future_tactile"] = FutureTactileHeads(width, len(cfg.recipe.future_steps),
                                                     cfg.tactile.encoder.patch_size ** 2)
    return {f"{name}.{k}": v for name, module in parts.items()
            for k, v in module.state_dict().items()}


def convert_pi05(input_path: str | Path, output: str | Path, cfg: ModelConfig, *,
                 tokenizer_model: str | Path | None = None, dtype: torch.dtype | None = None,
                 seed: int = 0, vtp_checkpoint: str | Path | None = None) -> Conversion:
    """Convert a pi0.5 safetensors file into a checkpoint directory for ``cfg`` (see module doc)."""
    converted = convert_state(read_tensors(input_path), cfg)
    with torch.device("meta"):
        model = VTLAModel(cfg)                  # names and shapes only: no memory
    fresh = tactile_state(cfg, seed, vtp_checkpoint)
    mapped, initialised = split_model_keys(model.state_dict(), converted)
    split_model_keys(model.state_dict(), converted | fresh)   # the fresh parts are the rest
    dtype = dtype or converted["embed_tokens.weight"].dtype
    state = {k: v.to(dtype).contiguous() for k, v in (converted | fresh).items()}
    tokenizer = make_tokenizer(tokenizer_model, cfg.state_bins)
    directory = save_checkpoint(output, model, NormStats.identity(), tokenizer, model_state=state)
    return Conversion(directory, mapped, initialised,
                      sum(state[k].numel() for k in mapped),
                      sum(state[k].numel() for k in initialised))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="star-convert-pi05", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--input", required=True, help="pi0.5 model.safetensors (openpi or LeRobot)")
    parser.add_argument("--output", required=True, help="checkpoint directory to write")
    parser.add_argument("--config", default="paper",
                        help="model preset or YAML whose sizes the file has (default: paper)")
    parser.add_argument("--vtp-checkpoint", help="VTP tactile encoder (safetensors) for the "
                                                 "tactile ViT (default: fresh)")
    parser.add_argument("--tokenizer", help="PaliGemma SentencePiece tokenizer.model "
                                            "(default: the built-in tokenizer)")
    parser.add_argument("--dtype", choices=sorted(DTYPES), help="saved dtype (default: the file's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the tactile parts' initialisation")
    return parser


@cli_main("star-convert-pi05")
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if not Path(args.input).is_file():
        raise FileNotFoundError(f"--input {args.input} is not a file")
    cfg = load_config(args.config)
    result = convert_pi05(args.input, args.output, cfg, tokenizer_model=args.tokenizer,
                          dtype=DTYPES.get(args.dtype), seed=args.seed,
                          vtp_checkpoint=args.vtp_checkpoint)
    print(f"[convert-pi05] {result.directory}: {len(result.mapped)} tensors "
          f"({result.mapped_parameters:,} parameters) from pi0.5; {len(result.initialised)} "
          f"tactile tensors ({result.initialised_parameters:,} parameters) "
          f"{'from VTP + ' if args.vtp_checkpoint else ''}freshly initialised")
    if args.tokenizer is None:
        print("[convert-pi05] note: the built-in tokenizer's ids are not PaliGemma's; train and "
              "run with PaliGemma's tokenizer.model (--tokenizer, sentencepiece_model) so the "
              "ported embedding reads the prompt as pi0.5 did")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
