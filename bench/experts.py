"""Scripted experts: how often each task's demonstration succeeds, through the real nodes.

For every task with an expert, ``star-collect`` runs the sim, the expert node and the recorder
on DDS for each seed, in lockstep with the sim paced at real time (``realtime``) and as fast as
the CPU allows (``fast``; lockstep makes both the same demonstration), and free-running as fast
as possible (``free``: the expert's commands land wherever the CPU puts them), and the sim's
episode status decides. The reference in the same run is the same
expert played directly against the simulator without ROS (``expert.rollout``): the ratio says
what the node path (DDS, sim-time timers, command timing) costs. Seeds 100-119 by default, not
the 0-19 the experts were tuned on. Then the exactness of the data path: the lockstep dataset is
replayed through the policy node (``star-eval --replay``: recorded chunks through
normalization, chunk execution with latency skipping and the safety limits, in lockstep) and
each replay must reach the subtask sequence the expert reached.

    python bench/experts.py [--tasks all] [--seeds 100:120] [--modes realtime,fast,free]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table  # noqa: E402

from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery  # noqa: E402
from star_policy.collect import collect, task_list  # noqa: E402
from star_policy.evaluation.metrics import wilson_interval  # noqa: E402
from star_policy.evaluation.replay import evaluate_replay, replay_trials  # noqa: E402
from star_sim_bridge.config import SimConfig  # noqa: E402
from star_sim_bridge.expert import plan_episode  # noqa: E402
from star_sim_bridge.expert.rollout import observe, rollout  # noqa: E402
from star_sim_bridge.simulator import Simulation  # noqa: E402


def direct(task: str, seeds: list[int]) -> list[str]:
    """Subtask sequences of the expert played against the simulator without ROS."""
    sequences = []
    for seed in seeds:
        sim = Simulation(SimConfig.load(None, task=task, seed=seed, realtime=False,
                                        render={"width": 64, "height": 64}))
        expert = plan_episode(sim.task, seed, observe(sim, 0.0))
        sequences.append(rollout(sim, expert.action, 120.0, done=lambda: expert.done).sequence)
    return sequences


def rate(sequences: list[str]) -> str:
    wins = sum(set(s) == {"1"} for s in sequences)
    low, high = wilson_interval(wins, len(sequences))
    return f"{wins}/{len(sequences)} [{low:.2f}, {high:.2f}]"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="100:120", help="start:stop")
    parser.add_argument("--modes", default="realtime,fast,free")
    parser.add_argument("--render-size", type=int, default=224)
    parser.add_argument("--no-replay", action="store_true", help="skip the replay check")
    parser.add_argument("--report", type=Path, default=Path("out/bench/experts.json"))
    args = parser.parse_args()
    start, stop = (int(v) for v in args.seeds.split(":"))
    seeds = list(range(start, stop))
    force_localhost_discovery()
    claim_domain_id()
    results, rows = {}, []
    for task in task_list(args.tasks):
        t0 = time.monotonic()
        entry = {"direct": direct(task, seeds), "direct_wall_s": round(time.monotonic() - t0, 1)}
        for mode in args.modes.split(","):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.monotonic()
                report = collect(Path(tmp) / "demos", task=task, episodes=len(seeds), seed=start,
                                 render_size=args.render_size, keep="all",
                                 realtime=mode == "realtime", lockstep=mode != "free", log=print)
                entry[mode] = [e["sequence"] for e in report["episodes"]]
                entry[f"{mode}_sim_s"] = float(np.mean([e["sim_s"] for e in report["episodes"]]))
                entry[f"{mode}_wall_s"] = round(time.monotonic() - t0, 1)
                if mode == "fast" and not args.no_replay:
                    dataset = Path(report["dataset"])
                    replay = evaluate_replay(dataset, replay_trials(dataset),
                                             render_size=args.render_size, log=print)["replay"]
                    entry["replay"] = {k: replay[k] for k in ("agreeing", "trials", "different")}
        results[task] = entry
        wins = lambda key: sum(set(s) == {"1"} for s in entry[key])  # noqa: E731
        first = args.modes.split(",")[0]
        rows.append([task, rate(entry["direct"]),
                     *(rate(entry[m]) for m in args.modes.split(",")),
                     *(f"{wins(m) / max(wins('direct'), 1):.2f}" for m in args.modes.split(",")),
                     (f"{entry['replay']['agreeing']}/{entry['replay']['trials']}"
                      if "replay" in entry else "-"),
                     f"{entry[first + '_sim_s']:.1f}"])
        print(f"[experts] {task}: {json.dumps(entry)}", flush=True)
    modes = args.modes.split(",")
    print_table(f"Scripted experts, seeds {start}-{stop - 1}: successes (95 % Wilson interval)",
                ["task", "direct (no ROS)", *(f"nodes, {m}" for m in modes),
                 *(f"{m} / direct" for m in modes), "replay = expert (lockstep)",
                 "sim s per episode"], rows)
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text(json.dumps({"seeds": seeds, "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
