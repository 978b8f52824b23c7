"""Benchmark: how close a checkpoint's chunks come to the demonstrations, on the frames it trained
on and on demonstrations of scenes it never saw, against holding the current state (the
reference any policy must beat). Tells underfitting (training frames no better than holding)
from overfitting (training frames close, new scenes far).

    source scripts/env.sh
    star-collect --output out/bench/heldout --task earbud_flipping --episodes 10 --seed 1000 --fast --render-size 64 --disturb
    python bench/chunk_errors.py --checkpoint out/bench/learn/run/checkpoints/last \\
        --dataset train=out/bench/learn/collect/dataset held-out=out/bench/heldout/dataset

Errors: ``star_policy.evaluation.offline`` (EE position in mm, both arms averaged), on every
``--every``-th frame of the first ``--episodes`` episodes of each dataset, over a chunk's first
``--steps`` steps (what the policy node plays before it replans) and over the whole chunk.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--dataset", nargs="+", required=True, metavar="NAME=DIR",
                        help="star-export datasets to compare, each named")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--steps", type=int, default=25)
    args = parser.parse_args()
    named = [d.split("=", 1) if "=" in d else (Path(d).parent.name, d) for d in args.dataset]

    import torch

    from star_policy.evaluation.offline import offline_chunk_errors
    from star_policy.model.policy import VTLAPolicy
    from star_policy.training.data import ChunkDataset

    torch.set_num_threads(1)
    policy = VTLAPolicy.from_checkpoint(args.checkpoint)
    rows = []
    for name, directory in named:
        data = ChunkDataset(directory, policy.model.cfg, policy.builder.prompt.tokenizer,
                            policy.norm_stats)

        def infer(index: int, data=data):
            o = data.raw_observation(index)
            return policy.infer(o.images, o.tactile_images, o.state, o.instruction, seed=index)

        episodes = range(min(args.episodes, len(data.episodes)))
        frames = [i for e in episodes for i in data.episode_samples(e)[::args.every]]
        start = time.monotonic()
        errors = offline_chunk_errors(infer, data, frames, steps=(args.steps, None))
        policy_e, hold_e = errors["policy"], errors["hold"]
        rows.append([name, len(episodes), len(frames), policy_e[args.steps].position_mm,
                     hold_e[args.steps].position_mm, policy_e["all"].position_mm,
                     hold_e["all"].position_mm, policy_e["all"].hand_rad, hold_e["all"].hand_rad,
                     time.monotonic() - start])
    print_table(f"Chunk error of {args.checkpoint} (EE position mm, both arms averaged; hand "
                f"joints rad) against holding the state",
                ["frames", "episodes", "chunks", f"policy, {args.steps} steps",
                 f"hold, {args.steps} steps", "policy, whole chunk", "hold, whole chunk",
                 "policy hand", "hold hand", "wall s"], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
