"""Single-seed overfit check: demonstrations of one scene, a short training, closed loop on that
scene. A policy trained on one seed must solve that seed; if it does not, something between the
data and the commands is broken (the data path itself is proven exact by replay mode).

Steps, each through the stack's own commands (subprocesses):

1. ``star-collect --task T --seed S --episodes 1 --variation-seed v`` for v = 0..N-1: N expert
   demonstrations of the same scene, differing by the expert's seeded per-episode variation
   (timing, approach offsets, grasp points; ``--variation-scale``, 0 for none) and, with
   ``--disturb``, by the sim's tracking disturbances the expert recovers from; ``star-export``
   merges their recordings into one dataset (one variation: that collection's dataset).
2. Reference in the same run: ``star-eval --replay DATASET --task T --seed S`` (the recorded
   chunks of the seed's first demonstration through the policy node, lockstep): what a perfect
   policy reaches through the same chunk execution.
3. ``star-train --dataset DATASET --config RECIPE`` (default config/training/overfit.yaml).
4. Offline chunk error on the training frames (``star_policy.evaluation.offline``): every
   ``--every``-th frame of every demonstration, sampled with a seeded noise per frame; EE position
   (mm), rotation (deg) and hand joints (rad) against the recorded actions over the first 10
   steps (a third of a second; the node replans after 25 by default) and the whole chunk;
   holding the current state gives the scale.
5. ``star-eval --checkpoint RUN/checkpoints/last --task T --seed S --episodes 1`` (lockstep),
   once per noise seed (``--trials``), for 1.5x the longest demonstration or until success,
   each trial recorded (``--mcap``).
6. The trials against the demonstrations (``bench/_trajectories.py``): when each hand first
   touched and lifted, and a chart of EE height, hand closure and touch over time.

    python bench/overfit.py [--task earbud_flipping] [--seed 0] [--variations 4]
                            [--variation-scale X] [--recipe overfit] [--steps N] [--trials 3]
                            [--disturb]
                            [--out out/bench/overfit]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import merged_dataset, policy_chunk_errors, print_table, run_logged  # noqa: E402


def run(cmd: list[str], log_path: Path) -> float:
    return run_logged(cmd, log_path, "overfit")


def collect(out: Path, args) -> tuple[Path, list[dict], float]:
    """N demonstrations of the seed; (dataset, their collect.json entries, wall s)."""
    wall, entries = 0.0, []
    for v in range(args.variations):
        target = out / "collect" / f"variation_{v}"
        wall += run(["star-collect", "--output", str(target), "--task", args.task,
                     "--episodes", "1", "--seed", str(args.seed), "--variation-seed", str(v),
                     "--render-size", str(args.render_size), "--overwrite",
                     *([] if args.variation_scale is None else
                       ["--variation-scale", str(args.variation_scale)]),
                     *(["--fast"] if args.fast else []), *(["--disturb"] if args.disturb else [])],
                    out / f"collect_{v}.log")
        report = json.loads((target / "collect.json").read_text(encoding="utf-8"))
        entries += [{**e, "variation_seed": v} for e in report["episodes"]]
    start = time.monotonic()
    dataset = merged_dataset([out / "collect" / f"variation_{v}" for v in range(args.variations)],
                             out, "overfit")
    return dataset, entries, wall + time.monotonic() - start


def closed_loop(command: list[str], report: Path, log: Path) -> tuple[dict, float]:
    wall = run([*command, "--report", str(report)], log)
    return json.loads(report.read_text(encoding="utf-8")), wall


def offline_errors(checkpoint: Path, dataset: Path, every: int) -> dict:
    """Chunk errors of the checkpoint on every ``every``-th training frame (seeded noise)."""
    return policy_chunk_errors(checkpoint, dataset, lambda data: range(0, len(data), every),
                               steps=(10, None))


def compare_trajectories(out: Path, dataset: Path) -> None:
    """The trials' episodes against the demonstrations: events table and chart."""
    from _trajectories import chart, event_rows, export_trials, read_trace

    from star_teleop.dataset.reader import episode_paths

    shutil.rmtree(out / "trial_dataset", ignore_errors=True)
    trials = [read_trace(p, f"noise {k}") for k, p in
              enumerate(export_trials(out / "trial_mcap", out / "trial_dataset"))]
    demos = [read_trace(p, f"{k}") for k, p in enumerate(episode_paths(dataset))]
    print_table(f"Where the trials leave the demonstrations (touch: summed force > 1 N; lift: "
                f"5 mm above the height at touch); chart {out / 'trajectories.png'}",
                ["episode", "side", "first touch (s)", "lift after it (s)", "peak force (N)"],
                event_rows(demos, trials))
    chart(demos, trials, out / "trajectories.png", f"overfit check: {dataset}")


def error_cells(errors) -> str:
    return f"{errors.position_mm:.1f} mm, {errors.rotation_deg:.1f} deg, {errors.hand_rad:.3f} rad"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="earbud_flipping")
    parser.add_argument("--seed", type=int, default=0, help="the scene seed")
    parser.add_argument("--variations", type=int, default=4,
                        help="demonstrations (expert variation seeds 0..N-1)")
    parser.add_argument("--variation-scale", type=float,
                        help="star-collect --variation-scale (default: the experts' config)")
    parser.add_argument("--recipe", default="overfit", help="star-train --config")
    parser.add_argument("--steps", type=int, help="star-train --steps (default: the recipe's)")
    parser.add_argument("--trials", type=int, default=3, help="closed-loop trials (noise seeds)")
    parser.add_argument("--every", type=int, default=5, help="offline error: every n-th frame")
    parser.add_argument("--render-size", type=int, default=64, help="camera images, square")
    parser.add_argument("--fast", action="store_true", help="star-collect --fast")
    parser.add_argument("--disturb", action="store_true",
                        help="star-collect --disturb: demonstrations that recover from "
                             "tracking disturbances")
    parser.add_argument("--out", type=Path, default=Path("out/bench/overfit"))
    parser.add_argument("--reuse-data", action="store_true",
                        help="keep an earlier run's demonstrations in --out (skip step 1)")
    args = parser.parse_args()
    out = args.out
    if out.exists() and not args.reuse_data:
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    begin = time.monotonic()
    result: dict = {"task": args.task, "seed": args.seed, "recipe": args.recipe,
                    "disturbed": args.disturb, "variation_scale": args.variation_scale}

    data_file = out / "demonstrations.json"
    if args.reuse_data and data_file.is_file():
        saved = json.loads(data_file.read_text(encoding="utf-8"))
        dataset, demos, collect_s = Path(saved["dataset"]), saved["episodes"], 0.0
    else:
        dataset, demos, collect_s = collect(out, args)
        data_file.write_text(json.dumps({"dataset": str(dataset), "episodes": demos,
                                         "wall_s": collect_s}, indent=1) + "\n")
    result.update(dataset=str(dataset), demonstrations=demos, collect_wall_s=collect_s)
    print(f"[overfit] {len(demos)} demonstrations of {args.task} seed {args.seed}: "
          f"{[d['sequence'] for d in demos]}, {collect_s:.0f} s", flush=True)

    eval_common = ["--task", args.task, "--seed", str(args.seed), "--episodes", "1",
                   "--render-size", str(args.render_size)]
    replay, replay_s = closed_loop(["star-eval", "--replay", str(dataset), *eval_common],
                                   out / "replay.json", out / "replay.log")
    result.update(replay=replay, replay_wall_s=replay_s)

    run_dir = out / "run"
    shutil.rmtree(run_dir, ignore_errors=True)
    train_s = run(["star-train", "--dataset", str(dataset), "--output", str(run_dir),
                   "--config", args.recipe, *(["--steps", str(args.steps)] if args.steps else [])],
                  out / "train.log")
    metrics = [json.loads(line) for line in
               (run_dir / "metrics.jsonl").read_text(encoding="utf-8").splitlines()]
    checkpoint = run_dir / "checkpoints" / "last"
    result.update(train_wall_s=train_s, train_steps=metrics[-1]["step"],
                  final_loss=metrics[-1]["loss"])

    errors = offline_errors(checkpoint, dataset, args.every)
    result["offline"] = {who: {str(k): e.as_dict() for k, e in errors[who].items()}
                         for who in ("policy", "hold")}

    seconds = 1.5 * max(d["sim_s"] for d in demos)
    trials, eval_s = [], 0.0
    for noise in range(args.trials):
        report, wall = closed_loop(
            ["star-eval", "--checkpoint", str(checkpoint), *eval_common, "--seconds",
             f"{seconds:.1f}", "--noise-seed", str(noise), "--mcap",
             str(out / "trial_mcap" / f"noise{noise}"), "--keep-all-mcap"],
            out / f"eval_noise{noise}.json", out / f"eval_noise{noise}.log")
        trials.append(report["trials"][0])
        eval_s += wall
    result.update(trials=trials, eval_wall_s=eval_s, wall_s=time.monotonic() - begin)
    (out / "overfit.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")

    wins = sum(t["success"] for t in trials)
    tcr = sum(t["task_completion_rate"] for t in trials) / len(trials)
    ref = replay["trials"][0]
    print_table(
        f"Single-seed overfit: {args.task} seed {args.seed}, {len(demos)} demonstrations "
        f"({sum(d.get('frames', 0) for d in demos)} frames), recipe {args.recipe}; chunk errors "
        "on the training frames (EE position, rotation, hand joints)",
        ["policy", "closed loop (lockstep)", "SR", "TCR", "chunk error, first 10 steps",
         "chunk error, 50 steps", "wall"],
        [["replay of the recorded chunks (reference)", ref["sequence"],
          f"{replay['success_rate']:.2f}", f"{replay['task_completion_rate']:.2f}", "0 (recorded)",
          "0 (recorded)", f"{replay_s:.0f} s"],
         [f"trained ({result['train_steps']} steps, loss {result['final_loss']:.3g})",
          " ".join(t["sequence"] for t in trials), f"{wins}/{len(trials)}", f"{tcr:.2f}",
          error_cells(errors["policy"][10]), error_cells(errors["policy"]["all"]),
          f"train {train_s:.0f} s, eval {eval_s:.0f} s"],
         ["holding the current state (scale)", "-", "-", "-", error_cells(errors["hold"][10]),
          error_cells(errors["hold"]["all"]), "-"]])
    compare_trajectories(out, dataset)
    print(f"\n[overfit] total {result['wall_s']:.0f} s: collection {collect_s:.0f} s, replay "
          f"{replay_s:.0f} s, training {train_s:.0f} s, offline errors "
          f"{errors['wall_s']:.0f} s, closed loop {eval_s:.0f} s; report {out / 'overfit.json'}")
    return 0 if wins == len(trials) else 1


if __name__ == "__main__":
    raise SystemExit(main())
