"""``star-eval`` (``ros2 run star_policy eval``): closed-loop evaluation of a checkpoint in the sim.

::

    star-eval --checkpoint runs/tiny/checkpoints/last --task multi_object_grasping \\
              --episodes 10 --seconds 12 --seed 1000 --report out/eval.json
    star-eval --checkpoint ... --task all --video out/video --mcap out/failed

Lockstep by default (``--no-lockstep``: the sim runs free): the sim waits for the policy node,
whose chunks count as arriving ``--latency-s`` after their request in sim time, so a trial's
outcome does not depend on this computer (:mod:`star_policy.control.lockstep`); the policy's
sampling noise is seeded (``--noise-seed``). ``--task`` takes a comma-separated list or
``all`` (default: the tasks of the dataset the checkpoint was trained on, as star-train recorded
them); the report has SR and TCR per task. ``--video DIR``: one MP4 per trial and a PNG
chart of SR/TCR per task; ``--mcap DIR``: the MCAP of every failed trial (``--keep-all-mcap``:
of every trial).

By default the sim node (``realtime:=false``: as fast as the CPU allows, everything on sim
time) and the policy node run in this process on real DDS; ``--external`` evaluates a sim and a
policy node already running on this ROS domain instead. Prints each trial and the paper's SR
and TCR; the JSON report holds every trial's subtask flags. ``--replay DATASET`` (no
checkpoint) replays the dataset's sim episodes through the policy node instead of a model
(:mod:`star_policy.evaluation.replay`) and reports how many reached the recorded outcome.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

from rclpy.parameter import Parameter

from star_msgs_py.cli import cli_main
from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery

from ..simulation import SIM_TIME, SimSession
from .metrics import summarize
from .runner import TrialRunner


def evaluate(checkpoint: str | None, *, task: str | Sequence[str], seeds: Sequence[int],
             seconds: float, external: bool = False, realtime: bool = False,
             render_size: int = 224, policy_parameters: dict | None = None,
             lockstep: bool = False, latency_s: float = 0.1, video_dir: Path | None = None,
             chart: Path | None = None, mcap_dir: Path | None = None,
             keep_all_mcap: bool = False, log=print) -> dict:
    """Run the trials of every task and return the summary (``metrics.summarize``), the same
    per task (``per_task``) and the setup."""
    from ..infer_node import PolicyNode
    from .chart import write_chart
    from .recording import TrialRecorder
    from .video import TrialVideo

    tasks = [task] if isinstance(task, str) else list(task)
    policy_parameters = dict(policy_parameters or {})
    if lockstep:
        policy_parameters.update({"lockstep.enabled": True, "lockstep.latency_s": float(latency_s)})
    with SimSession(task=tasks[0], seed=seeds[0], realtime=realtime, render_size=render_size,
                    launch_sim=not external, lockstep=lockstep and not external) as session:
        policy = None
        if not external:
            params = [SIM_TIME, Parameter("checkpoint", value=str(checkpoint)),
                      Parameter("enabled", value=False)]
            params += [Parameter(k, value=v) for k, v in policy_parameters.items()]
            policy = session.add(PolicyNode(context=session.context, parameter_overrides=params))
        observers = []
        if video_dir is not None:
            observers.append(session.add(TrialVideo(video_dir, context=session.context)))
        if mcap_dir is not None:
            observers.append(TrialRecorder(session, mcap_dir, keep_all_mcap))
        runner = TrialRunner(session, lockstep=lockstep, observers=observers)
        per_task = {t: runner.run(t, seeds, seconds, log) for t in tasks}
        report = summarize([r for results in per_task.values() for r in results])
        report["per_task"] = {t: {k: v for k, v in summarize(results).items() if k != "trials"}
                              for t, results in per_task.items()}
        if policy is not None:
            report["policy"] = policy_summary(policy, checkpoint, policy_parameters)
        if lockstep and session.sim is not None:
            report["lockstep_sim_timeouts"] = session.sim.runner.lockstep.timeouts
    report["setup"] = {"seconds": seconds, "seeds": list(seeds), "realtime": realtime,
                       "render_size": render_size, "external": external, "lockstep": lockstep,
                       "latency_s": latency_s if lockstep else None}
    chart = chart or (Path(video_dir) / "sr_tcr.png" if video_dir is not None else None)
    if chart is not None:
        report["chart"] = str(write_chart(report["per_task"], chart,
                                          f"{checkpoint or 'external policy'}"))
    return report


def task_list(text: str) -> list[str]:
    """``--task``: one task, a comma-separated list, or ``all`` (every config/tasks file)."""
    from star_sim_bridge.tasks.spec import available_tasks

    known = available_tasks()
    tasks = known if text == "all" else [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in known]
    if unknown or not tasks:
        raise ValueError(f"unknown task(s) {unknown or text!r}; known: {', '.join(known)}")
    return tasks


def trained_tasks(checkpoint: str | Path) -> list[str]:
    """The tasks of the dataset a checkpoint was trained on: recorded in its
    ``train_state.json`` by star-train, else read from the dataset it names there, if that is
    still on disk; [] when neither says."""
    from star_teleop.dataset.reader import dataset_tasks

    from ..training.checkpoints import STATE_JSON

    state = Path(checkpoint) / STATE_JSON
    if not state.is_file():
        return []
    info = json.loads(state.read_text(encoding="utf-8"))
    if info.get("tasks"):
        return list(info["tasks"])
    return dataset_tasks(info["dataset"]) if info.get("dataset") else []


def default_tasks(checkpoint: str | None, external: bool) -> list[str]:
    """``--task`` left out: the tasks the checkpoint was trained on (every one of them)."""
    if external or not checkpoint:
        raise ValueError("--task is required with --external (the policy node's checkpoint is "
                         "not known here)")
    tasks = trained_tasks(checkpoint)
    if not tasks:
        raise ValueError(f"--task is required: checkpoint {checkpoint} does not say which "
                         f"tasks it was trained on (no train_state.json naming its dataset)")
    return task_list(",".join(tasks))


def policy_summary(policy, checkpoint, parameters: dict | None) -> dict:
    """The in-process policy node's counters and timing: model wall time per chunk, and the
    latency that matters in the loop, newest observation -> first command, in sim time."""
    def median(values):
        return round(statistics.median(values), 2) if values else None
    latency = [(t.first_command_ns - t.newest_sample_ns) / 1e6 for t in policy.controller.timings
               if t.first_command_ns]
    return {"checkpoint": str(checkpoint), "counts": dict(policy.controller.counts),
            "inference_ms_median": median([1e3 * t for t in policy.worker.inference_s]),
            "observation_to_command_sim_ms_median": median(latency),
            "parameters": parameters or {}}


@cli_main("star-eval")
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="star-eval", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", help="checkpoint directory (not with --external)")
    parser.add_argument("--replay", type=Path, metavar="DATASET",
                        help="replay this exported sim dataset's episodes instead of a checkpoint "
                             "(default: all its episodes of --task, or of every task)")
    parser.add_argument("--task", default=None,
                        help="task, comma-separated tasks or 'all' (default: the tasks of the "
                             "dataset the checkpoint was trained on)")
    parser.add_argument("--episodes", type=int, default=None, help="default 10")
    parser.add_argument("--seed", type=int, default=None, help="seed of the first trial (1000)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="sim seconds per trial (12; replay: each recording's length)")
    parser.add_argument("--report", type=Path, help="write the JSON report here")
    parser.add_argument("--external", action="store_true",
                        help="use a sim and a policy node already running on this ROS domain")
    parser.add_argument("--realtime", action="store_true", help="pace the sim at real time")
    parser.add_argument("--render-size", type=int, default=224)
    parser.add_argument("--replan-steps", type=int, help="policy node parameter replan_steps")
    parser.add_argument("--temporal-ensemble", action="store_true",
                        help="policy node parameter temporal_ensemble")
    parser.add_argument("--rtc", action="store_true",
                        help="policy node parameter rtc.enabled (real-time chunking)")
    parser.add_argument("--mask-tactile", action="store_true",
                        help="policy node parameter inference.mask_tactile: every tactile token "
                             "hidden when sampling (the paper's 'tactile masked at inference')")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                        help="the sim waits for the policy (default; --no-lockstep: it runs free)")
    parser.add_argument("--latency-s", type=float, default=0.1,
                        help="lockstep: sim time from a chunk's request to its use (0.1)")
    parser.add_argument("--noise-seed", type=int, default=0,
                        help="policy node inference.seed (0; -1: random sampling noise)")
    parser.add_argument("--video", type=Path, metavar="DIR",
                        help="write one MP4 per trial and the SR/TCR chart (sr_tcr.png) here")
    parser.add_argument("--chart", type=Path, help="write the SR/TCR chart PNG here")
    parser.add_argument("--mcap", type=Path, metavar="DIR",
                        help="record every trial; keep the MCAP of the failed ones here")
    parser.add_argument("--keep-all-mcap", action="store_true",
                        help="with --mcap: keep successful trials' MCAPs too")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.replay is not None:
        return _replay_main(parser, args)
    args.episodes = 10 if args.episodes is None else args.episodes
    args.seed = 1000 if args.seed is None else args.seed
    args.seconds = 12.0 if args.seconds is None else args.seconds
    if not args.external and not args.checkpoint:
        parser.error("--checkpoint is required unless --external (or --replay)")
    params = {}
    if args.replan_steps is not None:
        params["replan_steps"] = args.replan_steps
    if args.temporal_ensemble:
        params["temporal_ensemble"] = True
    if args.rtc:
        params["rtc.enabled"] = True
    if args.mask_tactile:
        params["inference.mask_tactile"] = True
    params["inference.seed"] = args.noise_seed
    try:
        if args.task is None:
            tasks = default_tasks(args.checkpoint, args.external)
            print(f"[eval] task(s) {', '.join(tasks)}: the checkpoint's training dataset")
        else:
            tasks = task_list(args.task)
    except ValueError as exc:
        parser.error(str(exc))
    if args.task is not None and args.checkpoint:
        trained = trained_tasks(args.checkpoint)
        if trained and not set(tasks) & set(trained):
            print(f"[eval] warning: checkpoint {args.checkpoint} was trained on "
                  f"{', '.join(trained)}, not on {', '.join(tasks)}", file=sys.stderr)
    if not args.external:
        force_localhost_discovery()
        claim_domain_id()
    report = evaluate(args.checkpoint, task=tasks,
                      seeds=list(range(args.seed, args.seed + args.episodes)),
                      seconds=args.seconds, external=args.external, realtime=args.realtime,
                      render_size=args.render_size, policy_parameters=params,
                      lockstep=args.lockstep, latency_s=args.latency_s, video_dir=args.video,
                      chart=args.chart, mcap_dir=args.mcap, keep_all_mcap=args.keep_all_mcap)
    for name, summary in report["per_task"].items():
        print(f"[eval] {name}: {summary['episodes']} trials, SR {summary['success_rate']:.2f}, "
              f"TCR {summary['task_completion_rate']:.3f}")
    print(f"[eval] {report['episodes']} trials of {', '.join(report['tasks'])}: "
          f"SR {report['success_rate']:.2f}, TCR {report['task_completion_rate']:.3f}; "
          f"per subtask {json.dumps({k: round(v, 2) for k, v in report['subtask_completion_rates'].items()})}")
    _write_report(report, args.report)
    return 0


def _write_report(report: dict, path: Path | None) -> None:
    if path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
        print(f"[eval] report {path}")


def _replay_main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``--replay DATASET``: the dataset's sim episodes through the policy node."""
    from .replay import evaluate_replay, replay_trials

    if args.checkpoint or args.external:
        parser.error("--replay runs its own policy node: no --checkpoint, no --external")
    seeds = None
    if args.seed is not None or args.episodes is not None:
        seeds = range(args.seed or 0, (args.seed or 0) + (args.episodes or 10))
    try:
        trials = replay_trials(args.replay, args.task, seeds, args.seconds)
    except ValueError as exc:
        parser.error(str(exc))
    force_localhost_discovery()
    claim_domain_id()
    params = {"replan_steps": args.replan_steps} if args.replan_steps is not None else {}
    if args.temporal_ensemble:
        params["temporal_ensemble"] = True
    report = evaluate_replay(args.replay, trials, realtime=args.realtime,
                             render_size=args.render_size, policy_parameters=params,
                             lockstep=args.lockstep, latency_s=args.latency_s,
                             video_dir=args.video, mcap_dir=args.mcap)
    replay = report["replay"]
    print(f"[eval] replay of {args.replay}: {replay['agreeing']} of {replay['trials']} trials "
          f"reached the recorded subtask sequence ({100 * replay['agreement']:.0f} %); SR "
          f"{report['success_rate']:.2f}, TCR {report['task_completion_rate']:.3f}")
    _write_report(report, args.report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
