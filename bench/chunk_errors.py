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
``--first-frames`` compares each episode's first frame only: the chunk that has to find the
object from the first images, where the EE rotation error shows whether the policy sees which way
to grasp.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import policy_chunk_errors, print_table  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--dataset", nargs="+", required=True, metavar="NAME=DIR",
                        help="star-export datasets to compare, each named")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--steps", type=int, default=25)
    parser.add_argument("--first-frames", action="store_true",
                        help="each episode's first frame only (instead of every --every-th)")
    args = parser.parse_args()
    named = [d.split("=", 1) if "=" in d else (Path(d).parent.name, d) for d in args.dataset]

    picked = slice(0, 1) if args.first_frames else slice(None, None, args.every)

    def frames(data):
        return [i for e in range(min(args.episodes, len(data.episodes)))
                for i in data.episode_samples(e)[picked]]

    rows = []
    for name, directory in named:
        errors = policy_chunk_errors(args.checkpoint, Path(directory), frames,
                                     steps=(args.steps, None))
        policy_e, hold_e = errors["policy"], errors["hold"]
        rows.append([name, errors["chunks"], policy_e[args.steps].position_mm,
                     hold_e[args.steps].position_mm, policy_e["all"].position_mm,
                     hold_e["all"].position_mm, policy_e["all"].rotation_deg,
                     hold_e["all"].rotation_deg, policy_e["all"].hand_rad, hold_e["all"].hand_rad,
                     errors["wall_s"]])
    print_table(f"Chunk error of {args.checkpoint} (EE position mm and rotation deg, both arms "
                f"averaged; hand joints rad) against holding the state",
                ["frames", "chunks", f"policy, {args.steps} steps",
                 f"hold, {args.steps} steps", "policy, whole chunk", "hold, whole chunk",
                 "policy rotation", "hold rotation", "policy hand", "hold hand", "wall s"], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
