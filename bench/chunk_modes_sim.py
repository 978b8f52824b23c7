"""Chunk execution modes in closed loop: replanning vs temporal ensembling vs real-time chunking
at injected inference delays, SR and TCR of a trained checkpoint on the same trials (issue 14
item 4, the part with the sim; ``bench/chunk_modes.py`` measures the command discontinuity).

Every cell runs ``star-eval`` in lockstep with ``--latency-s`` = the delay (the sim stands still
while the policy computes, then the chunk takes over that much sim time after its request, as a
slower computer would have it), once per noise seed, on the same scene seeds; rows are modes,
columns delays. Wilson 95 % intervals.

    python bench/chunk_modes_sim.py --checkpoint RUN/checkpoints/last --task earbud_flipping
        [--seed 0 --episodes 1] [--noise-seeds 0:5] [--delays 0,100,200,400] [--seconds 31.9]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, run_logged  # noqa: E402

from star_policy.evaluation.metrics import wilson_interval  # noqa: E402

MODES = {"replan": [], "temporal ensemble": ["--temporal-ensemble"], "RTC": ["--rtc"]}


def cell(trials: list[dict]) -> str:
    wins = sum(t["success"] for t in trials)
    low, high = wilson_interval(wins, len(trials))
    tcr = sum(t["task_completion_rate"] for t in trials) / len(trials)
    return f"{wins}/{len(trials)} [{low:.2f}, {high:.2f}], TCR {tcr:.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--task", required=True)
    parser.add_argument("--seed", type=int, default=0, help="first scene seed")
    parser.add_argument("--episodes", type=int, default=1, help="scene seeds per noise seed")
    parser.add_argument("--noise-seeds", default="0:5", help="start:stop")
    parser.add_argument("--delays", default="0,100,200,400", help="ms, comma-separated")
    parser.add_argument("--replan-steps", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=31.9, help="sim seconds per trial")
    parser.add_argument("--render-size", type=int, default=64)
    parser.add_argument("--out", type=Path, default=Path("out/bench/chunk_modes_sim"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    start, stop = (int(v) for v in args.noise_seeds.split(":"))
    delays = [int(d) for d in args.delays.split(",")]
    begin, results, rows = time.monotonic(), {}, []
    for mode, flags in MODES.items():
        row = [mode]
        for delay in delays:
            trials = []
            for noise in range(start, stop):
                report = args.out / f"{mode.replace(' ', '_')}_{delay}ms_noise{noise}.json"
                run_logged(["star-eval", "--checkpoint", str(args.checkpoint), "--task", args.task,
                            "--seed", str(args.seed), "--episodes", str(args.episodes),
                            "--seconds", str(args.seconds), "--render-size", str(args.render_size),
                            "--replan-steps", str(args.replan_steps), "--latency-s",
                            str(delay / 1000), "--noise-seed", str(noise), *flags,
                            "--report", str(report)], report.with_suffix(".log"), "modes")
                trials += json.loads(report.read_text())["trials"]
            results[f"{mode} {delay}"] = [t["sequence"] for t in trials]
            row.append(cell(trials))
            print(f"[modes] {mode}, {delay} ms: {' '.join(results[f'{mode} {delay}'])} "
                  f"({(time.monotonic() - begin) / 60:.1f} min)", flush=True)
        rows.append(row)
    (args.out / "chunk_modes_sim.json").write_text(json.dumps(results, indent=1) + "\n")
    print_table(f"Chunk execution modes, {args.task} seeds {args.seed}..{args.seed + args.episodes - 1}"
                f" x noise seeds {start}..{stop - 1}, lockstep, replan every {args.replan_steps} "
                f"steps; SR [95 % Wilson], TCR", ["mode", *(f"{d} ms" for d in delays)], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
