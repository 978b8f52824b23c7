"""Learning in sim, end to end on this machine: scripted demonstrations -> STAR training ->
closed-loop evaluation on held-out seeds, each step through the stack's own commands.

1. ``star-collect --task A,B --episodes N --seed 0 --fast``: one multi-task dataset of the
   scripted experts' demonstrations (scene seeds 0..N-1 per task).
2. ``star-train --stage vtp --config vtp_sim``: visual-tactile pretraining of the tactile encoder
   on those demonstrations (skipped by recipes without VTP, e.g. ``--ablation wo_vtp``).
3. ``star-train --config sim``: the policy (one model for every task), within the time left.
4. ``star-eval --checkpoint ... --seed 1000 --episodes 20``: the policy node and the sim on DDS in
   lockstep, on scene seeds disjoint from the training ones; SR and TCR with 95 % Wilson intervals.

The whole run keeps to ``--budget-min`` (90 by default): training gets what collection, VTP and
the evaluation estimate leave. Progress and the time left are printed throughout.

    python bench/learn.py [--tasks earbud_flipping,stacked_book_retrieval] [--episodes 40]
                          [--ablation NAME] [--eval-episodes 20] [--out out/bench/learn]
                          [--disturb] [--variation-scale X] [--mask-tactile]
                          [--ship | --ship-only]

``--mask-tactile`` evaluates the same checkpoint a second time with every tactile token hidden
(the paper's "tactile masked at inference"); ``--ship`` copies the checkpoint, with a README of
how it was made and how it scored, to ``config/policies/default`` (the shipped policy);
``--ship-only`` ships the finished run in ``--out`` without running anything.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import merged_dataset, print_table, run_logged  # noqa: E402

DEFAULT_TASKS = "earbud_flipping,stacked_book_retrieval"
# wall s per sim s of a lockstep trial of the sim preset: 1.1-1.2 alone, 1.4 beside other work
EVAL_WALL_PER_SIM_S = 1.3
COLLECT_S_PER_EPISODE = 20.0  # wall s per --fast demonstration (earbud 10-20 s, books 28-50 s here)


def progress(line: str) -> bool:
    """The child's lines worth showing as progress (not every ROS log line)."""
    return line.startswith(("[collect] episode", "[collect] dataset", "[vtp] step", "[eval]",
                            "[train] step"))


class Clock:
    """Elapsed and remaining time of the run's budget, for the progress lines."""

    def __init__(self, budget_s: float):
        self.start, self.budget_s = time.monotonic(), budget_s

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    @property
    def left(self) -> float:
        return self.budget_s - self.elapsed

    def stage(self, name: str, eta_s: float | None = None) -> None:
        eta = f", this stage ~{eta_s / 60:.0f} min" if eta_s else ""
        print(f"\n[learn] {name}: {self.elapsed / 60:.1f} min elapsed, {self.left / 60:.1f} min "
              f"of the budget left{eta}", flush=True)


def trial_length(episodes: list[dict], task: str) -> float:
    """Sim seconds of the task's longest successful demonstration (of any, if none succeeded):
    a failed one runs to the expert's timeout, and trials that long made the evaluation
    overrun the budget (a 40 s failure next to successes of 9-24 s)."""
    durations = [e["sim_s"] for e in episodes if e["task"] == task]
    successful = [e["sim_s"] for e in episodes if e["task"] == task and e.get("success")]
    return max(successful or durations)


def recipe_config(recipe: str, ablation: str | None, out: Path) -> str:
    """The policy recipe, with the ablation written in (star-train takes a recipe file)."""
    if ablation is None:
        return recipe
    import yaml

    from star_policy.training.config import load_train_config

    data = load_train_config(recipe).to_dict()
    data["model"]["ablation"] = ablation
    path = out / f"{recipe}+{ablation}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return str(path)


def uses_vtp(recipe: str) -> bool:
    from star_policy.training.config import load_train_config

    model = load_train_config(recipe).model.build()
    return model.recipe.use_tactile and model.recipe.vtp_init


def wilson_cell(rate: float, n: int) -> str:
    from star_policy.evaluation.metrics import wilson_interval

    low, high = wilson_interval(rate * n, n)
    return f"{rate:.2f} [{low:.2f}, {high:.2f}]"


def results_table(result: dict) -> str:
    """The run's SR/TCR table (printed; the shipped policy's README keeps it)."""
    n = result["eval_seeds"][1] - result["eval_seeds"][0] + 1
    first, last = result["train_seeds"]
    rows = [[task, f"{result['demonstrations']} (seeds {first}-{last})",
             "{} (seeds {}-{})".format(n, *result["eval_seeds"]),
             wilson_cell(s["success_rate"], n), wilson_cell(s["task_completion_rate"], n),
             json.dumps({k: round(v, 2) for k, v in s["subtask_completion_rates"].items()})]
            for task, s in result["per_task"].items()]
    name = result["recipe"] + (f"+{result['ablation']}" if result["ablation"] else "")
    title = (f"Learning in sim: recipe {name}, {result['train_steps']} training steps "
             f"(flow loss {result['final_flow_loss']:.3f}), lockstep evaluation; SR and TCR "
             "with 95 % Wilson intervals")
    return print_table(title, ["task", "demonstrations", "evaluation trials", "SR", "TCR",
                               "per subtask"], rows)


def ship(out: Path, result: dict, table: str) -> Path:
    """The run's checkpoint as the shipped policy, with how it was made and how it scored."""
    from star_msgs_py.paths import config_dir
    from star_policy.model.checkpoint import ship_checkpoint

    command = result["command"]
    readme = (f"# The shipped policy\n\nTrained and evaluated by `{command}` (bench/learn.py: "
              f"scripted demonstrations of scene seeds {result['train_seeds'][0]}-"
              f"{result['train_seeds'][1]} per task, star-train, star-eval in lockstep on seeds "
              f"{result['eval_seeds'][0]}-{result['eval_seeds'][1]}), {time.strftime('%Y-%m-%d')}."
              f" The EMA weights.\n\n{table}\n")
    target = ship_checkpoint(out / "run" / "checkpoints" / "last",
                             config_dir() / "policies" / "default", readme)
    keys = ("command", "tasks", "train_seeds", "eval_seeds", "recipe", "ablation", "disturbed",
            "successful_only", "variation_scale", "render_size", "train_steps", "final_flow_loss",
            "trial_s", "per_task")
    summary = {k: result.get(k) for k in keys}
    (target / "learn.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    return target


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", default=DEFAULT_TASKS, help="comma-separated task names")
    parser.add_argument("--episodes", type=int, default=40, help="demonstrations per task")
    parser.add_argument("--recipe", default="sim", help="star-train --config of the policy")
    parser.add_argument("--ablation", help="a model ablation (config/model/ablations.yaml)")
    parser.add_argument("--vtp-recipe", default="vtp_sim")
    parser.add_argument("--steps", type=int, help="star-train --steps (default: the recipe's)")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--eval-seed", type=int, default=1000,
                        help="first evaluation scene seed (training uses 0..episodes-1)")
    parser.add_argument("--trial-factor", type=float, default=1.5,
                        help="a trial's sim seconds: this times the task's longest successful "
                             "demonstration")
    parser.add_argument("--render-size", type=int, default=64)
    parser.add_argument("--disturb", action="store_true",
                        help="star-collect --disturb: demonstrations recovering from the sim's "
                             "tracking disturbances (DART)")
    parser.add_argument("--variation-scale", type=float,
                        help="star-collect --variation-scale: the experts' per-episode variation "
                             "(default: config/experts/variation.yaml; 0: the nominal plan; "
                             "with --data only recorded: give the one the data was made with)")
    parser.add_argument("--successful-only", action="store_true",
                        help="star-collect --successful-only: train on the successful "
                             "demonstrations only (default: every one that completed a subtask)")
    parser.add_argument("--budget-min", type=float, default=90.0, help="the whole run's budget")
    parser.add_argument("--out", type=Path, default=Path("out/bench/learn"))
    parser.add_argument("--mask-tactile", action="store_true",
                        help="also evaluate with tactile masked at inference (star-eval --mask-tactile)")
    parser.add_argument("--ship", action="store_true",
                        help="ship the checkpoint as config/policies/default")
    parser.add_argument("--ship-only", action="store_true",
                        help="run nothing: ship the finished run in --out (its learn.json and "
                             "checkpoint) as config/policies/default")
    parser.add_argument("--data", type=Path, nargs="+",
                        help="earlier star-collect outputs to reuse instead of "
                             "step 1; several are merged by star-export")
    args = parser.parse_args()
    tasks = [t for t in args.tasks.split(",") if t]
    if args.mask_tactile and args.ablation == "wo_tactile":
        parser.error("--mask-tactile needs a policy with tactile input (not --ablation wo_tactile)")
    if args.data is None and args.eval_seed < args.episodes:
        parser.error(f"--eval-seed {args.eval_seed} overlaps the training seeds 0..{args.episodes - 1}")
    out = args.out
    if args.ship_only:
        result = json.loads((out / "learn.json").read_text(encoding="utf-8"))
        if "command" not in result:
            parser.error(f"{out / 'learn.json'} does not say which command made it (an older "
                         "run): add its \"command\" to ship it")
        print(f"[learn] shipped as {ship(out, result, results_table(result))}")
        return 0
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    clock = Clock(args.budget_min * 60)
    result: dict = {"command": "python bench/learn.py " + " ".join(sys.argv[1:]),
                    "tasks": tasks,
                    "eval_seeds": [args.eval_seed, args.eval_seed + args.eval_episodes - 1],
                    "recipe": args.recipe, "ablation": args.ablation, "disturbed": args.disturb,
                    "successful_only": args.successful_only,
                    "variation_scale": args.variation_scale, "render_size": args.render_size}
    variants = [("", [])] + ([(" tactile masked", ["--mask-tactile"])] if args.mask_tactile else [])

    if args.data is None:
        clock.stage("1/4 demonstrations", len(tasks) * args.episodes * COLLECT_S_PER_EPISODE)
        result["collect_wall_s"] = run_logged(
            ["star-collect", "--output", str(out / "collect"), "--task", ",".join(tasks),
             "--episodes", str(args.episodes), "--seed", "0", "--fast",
             "--render-size", str(args.render_size), *(["--disturb"] if args.disturb else []),
             *(["--successful-only"] if args.successful_only else []),
             *([] if args.variation_scale is None else
               ["--variation-scale", str(args.variation_scale)])],
            out / "collect.log", "learn", progress)
    sources = args.data or [out / "collect"]
    dataset = merged_dataset(sources, out, "learn")
    collected = {"episodes": [e for d in sources for e in json.loads(
        (d / "collect.json").read_text(encoding="utf-8"))["episodes"] if e.get("kept", True)]}
    missing = [t for t in tasks if not any(e["task"] == t for e in collected["episodes"])]
    if missing:
        raise SystemExit(f"[learn] no demonstrations of {missing} in {[str(d) for d in sources]}")
    result["demonstrations"] = len(collected["episodes"])
    seeds = [e["seed"] for e in collected["episodes"]]
    result["train_seeds"] = [min(seeds), max(seeds)]
    if set(seeds) & set(range(args.eval_seed, args.eval_seed + args.eval_episodes)):
        raise SystemExit(f"[learn] evaluation seeds {args.eval_seed}.. overlap the "
                         f"demonstrations' seeds {min(seeds)}-{max(seeds)}")
    trial_s = {task: round(args.trial_factor * trial_length(collected["episodes"], task), 1)
               for task in tasks}
    result["trial_s"] = trial_s                  # per task
    eval_estimate = (len(variants) * args.eval_episodes * sum(trial_s.values())
                     * EVAL_WALL_PER_SIM_S)

    config = recipe_config(args.recipe, args.ablation, out)
    train_cmd = ["star-train", "--dataset", str(dataset), "--output", str(out / "run"),
                 "--config", config, "--no-progress",
                 *(["--steps", str(args.steps)] if args.steps else [])]
    if uses_vtp(config):
        clock.stage("2/4 visual-tactile pretraining (VTP)")
        result["vtp_wall_s"] = run_logged(
            ["star-train", "--stage", "vtp", "--dataset", str(dataset), "--output",
             str(out / "vtp"), "--config", args.vtp_recipe, "--no-progress"],
            out / "vtp.log", "learn", progress)
        train_cmd += ["--vtp-checkpoint", str(out / "vtp" / "tactile_encoder.safetensors")]

    budget = clock.left - eval_estimate - 120
    if budget < 300:
        raise SystemExit(f"[learn] only {budget:.0f} s left for training: raise --budget-min")
    clock.stage("3/4 policy training", budget)
    result["train_wall_s"] = run_logged([*train_cmd, "--time-budget", f"{budget:.0f}"],
                                        out / "train.log", "learn", progress)
    metrics = [json.loads(line) for line in
               (out / "run" / "metrics.jsonl").read_text(encoding="utf-8").splitlines()]
    result.update(train_steps=metrics[-1]["step"], final_flow_loss=metrics[-1]["flow"])

    clock.stage("4/4 closed-loop evaluation (lockstep)", eval_estimate)
    per_task, result["eval_wall_s"] = {}, 0.0
    for variant, extra in variants:
        for task in tasks:
            name = f"{task}{variant.replace(' ', '_')}"
            result["eval_wall_s"] += run_logged(
                ["star-eval", "--checkpoint", str(out / "run" / "checkpoints" / "last"),
                 "--task", task, "--seed", str(args.eval_seed), "--episodes", str(args.eval_episodes),
                 "--seconds", f"{trial_s[task]:.1f}", "--render-size", str(args.render_size),
                 "--report", str(out / f"eval_{name}.json"), *extra],
                out / f"eval_{name}.log", "learn", progress)
            per_task[task + variant] = json.loads(
                (out / f"eval_{name}.json").read_text(encoding="utf-8"))["per_task"][task]
    result.update(per_task=per_task, wall_s=clock.elapsed)
    (out / "learn.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")

    table = results_table(result)
    print(f"\n[learn] total {clock.elapsed / 60:.1f} min: collection "
          f"{result.get('collect_wall_s', 0) / 60:.1f}, VTP {result.get('vtp_wall_s', 0) / 60:.1f}, "
          f"training {result['train_wall_s'] / 60:.1f}, evaluation "
          f"{result['eval_wall_s'] / 60:.1f}; report {out / 'learn.json'}")
    if args.ship:
        print(f"[learn] shipped as {ship(out, result, table)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
