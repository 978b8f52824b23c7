"""``star-collect`` (``ros2 run star_policy collect``): a demonstration dataset from the simulator,
no hardware: the sim node, the scripted expert node and the recorder node run in this process
on real DDS on sim time (the sim paced at real time, so the expert's 30 Hz commands keep up on
a loaded CPU; ``--fast``: as fast as the CPU allows); each episode is reset with its own seed,
recorded to MCAP while the expert plays it, and the kept episodes are exported to the 30 Hz
HDF5 training dataset (``star-export``'s code). The sim runs in lockstep with the expert by
default (``--no-lockstep``: free), so a demonstration is the same on any CPU. Several tasks (``--task a,b`` or ``all``) make
one multi-task dataset. As an operator would, it discards (recorder ``discard_episode``) the
episodes in which the expert completed no subtask, unless ``--keep-failed``
(``--successful-only``: every episode that did not complete them all). Prints and writes
(``collect.json``) every episode's subtask sequence, so what the demonstrations achieve is on
record. The output directory must be new, empty or a previous output of star-collect (which
``--overwrite`` replaces): nothing else is ever deleted.

::

    star-collect --output out/demos --episodes 8 [--task all] [--seed 0] [--variation-seed 0]
                 [--disturb]

Layout: ``<output>/episodes/<name>/`` (recorded MCAP), ``<output>/dataset/`` (for star-train).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from rclpy.parameter import Parameter

from star_msgs_py import contract
from star_msgs_py.cli import cli_main
from star_msgs_py.contract import SERVICES
from star_msgs_py.runtime import claim_domain_id, force_localhost_discovery

from .simulation import SIM_TIME, SimSession, call, wait_for

REPORT = "collect.json"
KEEP = {"all": lambda status: True,                          # --keep-failed
        "progress": lambda status: any(status.completed),    # an operator's default
        "success": lambda status: status.success}            # --successful-only
"""Which recorded episodes a collection keeps, by the sim's final episode status."""


def task_list(spec: str) -> list[str]:
    """``"all"`` or a comma-separated list -> task names with an expert; unknown ones raise."""
    from star_sim_bridge.expert import PLANNERS, load_expert_config
    from star_sim_bridge.tasks.spec import available_tasks

    experts = sorted(t for t in load_expert_config() if t in PLANNERS)
    tasks = experts if spec.strip() == "all" else [t.strip() for t in spec.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in experts]
    if unknown or not tasks:
        raise ValueError(f"no scripted expert for {unknown or spec!r}; tasks with one: {experts} "
                         f"(all tasks: {available_tasks()})")
    return tasks


def prepare_output(output: Path, overwrite: bool) -> None:
    """Refuse a directory that holds anything but a previous star-collect output; replace that
    only with ``overwrite``."""
    if output.exists() and any(output.iterdir()):
        ours = (output / REPORT).is_file() and {p.name for p in output.iterdir()} <= {
            REPORT, "episodes", "dataset"}
        if not ours:
            raise FileExistsError(f"{output} is not empty and not a star-collect output: "
                                  "choose a new directory")
        if not overwrite:
            raise FileExistsError(f"{output} holds an earlier star-collect output: pass "
                                  "--overwrite to replace it")
        for name in ("episodes", "dataset"):
            shutil.rmtree(output / name, ignore_errors=True)
        (output / REPORT).unlink()


def refused_at(expert, episode_start_ns: int) -> bool:
    """Whether the expert node refused to plan the episode that started at ``episode_start_ns``."""
    return expert.refused is not None and expert.refused[0] == episode_start_ns


def collect(output: str | Path, *, task: str | Sequence[str], episodes: int, seed: int = 0,
            render_size: int = 224, keep: str = "progress", realtime: bool = True,
            lockstep: bool = True, variation_seed: int = 0, variation_scale: float | None = None,
            disturb: bool = False, overwrite: bool = False, timeout_s: float = 300.0,
            log=print) -> dict:
    """Record ``episodes`` expert episodes of each task (seeds ``seed``, ``seed + 1``, ...) and
    export the kept ones (``keep``: :data:`KEEP`) into one dataset; returns the report (also
    written to ``<output>/collect.json``). ``variation_scale`` scales the demonstrations' own variation
    (default: config/experts/variation.yaml; 0: the nominal plan). ``disturb``: the sim's
    tracking disturbances, seeded by ``variation_seed`` (:mod:`star_sim_bridge.disturbance`)."""
    from star_sim_bridge.expert_node import ExpertNode
    from star_teleop.record_node import RecorderNode

    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if keep not in KEEP:
        raise ValueError(f"keep must be one of {sorted(KEEP)}, got {keep!r}")
    tasks = [task] if isinstance(task, str) else list(task)
    output = Path(output)
    prepare_output(output, overwrite)
    report = {"tasks": tasks, "source": "scripted expert (star_sim_bridge.expert)",
              "variation_seed": variation_seed, "variation_scale": variation_scale,
              "disturbed": disturb, "realtime": realtime,
              "lockstep": lockstep, "episodes": []}
    with SimSession(task=tasks[0], seed=seed, render_size=render_size, realtime=realtime,
                    lockstep=lockstep,
                    disturbance_seed=variation_seed if disturb else None) as session:
        expert = session.add(ExpertNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("variation_seed", value=int(variation_seed)),
            *([] if variation_scale is None else
              [Parameter("variation_scale", value=float(variation_scale))]),
            Parameter("lockstep.enabled", value=lockstep)]))
        recorder = session.add(RecorderNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("output_dir", value=str(output / "episodes")),
            Parameter("task", value=tasks[0]), Parameter("operator", value="scripted_expert"),
            Parameter("min_free_space_mb", value=100.0)]))
        trigger = contract.service_class(SERVICES["recorder/start"].srv_type)
        clients = {key: session.probe.create_client(trigger, SERVICES[key].name)
                   for key in ("recorder/start", "recorder/stop", "recorder/discard")}
        total = len(tasks) * episodes
        for n, (name, k) in enumerate((t, k) for t in tasks for k in range(episodes)):
            wall = time.monotonic()
            try:
                entry = _record_episode(session, expert, recorder, clients, trigger, name,
                                        seed + k, keep, timeout_s)
            except (RuntimeError, TimeoutError) as exc:   # this episode is lost, not the run
                _discard_quietly(clients["recorder/discard"], trigger, timeout_s)
                entry = {"task": name, "seed": seed + k, "mcap": None, "kept": False,
                         "error": f"{type(exc).__name__}: {exc}"}
            entry["wall_s"] = round(time.monotonic() - wall, 2)
            report["episodes"].append(entry)
            log(f"[collect] episode {n + 1}/{total} {name} seed {seed + k}: " + (
                f"failed: {entry['error']}" if "error" in entry else
                f"subtasks {entry['sequence']} (TCR {entry['task_completion_rate']:.2f}), "
                f"{entry['sim_s']:.1f} sim s in {entry['wall_s']:.1f} s"
                f"{'' if entry['kept'] else ', discarded'}"))
    report["success_rate"] = {t: sum(e.get("success", False) for e in report["episodes"]
                                     if e["task"] == t) / episodes for t in tasks}
    dataset = output / "dataset"
    try:
        if not any(e["kept"] for e in report["episodes"]):
            raise RuntimeError(f"no episode to export: all {total} were discarded (keep={keep!r}) "
                               "or failed")
        index = export_kept(report["episodes"], dataset, log)
        report["dataset"] = str(dataset)
        report["frames"] = index["frames"]
    finally:                     # what happened to every episode is on record either way
        (output / REPORT).write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    log(f"[collect] dataset {dataset}: {len(index['episodes'])} episodes, {index['frames']} frames")
    return report


def _record_episode(session: SimSession, expert, recorder, clients: dict, trigger, task: str,
                    seed: int, keep: str, timeout_s: float) -> dict:
    """Reset to ``task``/``seed``, record the expert's episode, keep or discard it; its entry.
    ``clients``: the recorder's Trigger service clients (``trigger`` their type) by key."""
    recorder.set_parameters([Parameter("task", value=task)])
    start = session.reset(task, seed, timeout_s).episode_start_ns   # drops older plans
    wait_for(lambda: expert.playing == start or refused_at(expert, start),
             timeout_s, "the expert's plan")
    if expert.playing != start:
        raise RuntimeError(f"the scripted expert refused: {expert.refused[1]}")
    started = call(clients["recorder/start"].call_async(trigger.Request()),
                   timeout_s, "recorder start")
    if not started.success:
        raise RuntimeError(f"recorder start failed: {started.message}")
    start_ns = session.now_ns()
    wait_for(lambda: not expert.executing.is_set(), timeout_s, "the expert's episode")
    status = session.status
    kept = KEEP[keep](status)
    end = "recorder/stop" if kept else "recorder/discard"
    stopped = call(clients[end].call_async(trigger.Request()), timeout_s, end)
    if not stopped.success:
        raise RuntimeError(f"{end} failed: {stopped.message}")
    return {"task": task, "seed": seed, "mcap": started.message if kept else None, "kept": kept,
            "sequence": status.sequence, "task_completion_rate": status.task_completion_rate,
            "success": status.success, "sim_s": round((session.now_ns() - start_ns) / 1e9, 2)}


def _discard_quietly(client, trigger, timeout_s: float) -> None:
    """After a failed episode: discard a recording it may have left open (none: refused)."""
    try:
        call(client.call_async(trigger.Request()), timeout_s, "recorder discard")
    except TimeoutError:
        pass


def export_kept(entries: list[dict], dataset: Path, log=print) -> dict:
    """Export every kept episode of ``entries`` into ``dataset`` and write its index (returned).
    An episode that fails to export gets ``export_error`` and stays out; the others go in."""
    from star_teleop.dataset.export import export_episode, write_dataset_index
    from star_teleop.dataset.settings import ExportSettings

    settings = ExportSettings.from_file()
    for entry in (e for e in entries if e["kept"]):
        try:
            entry["frames"] = export_episode(entry["mcap"], dataset, settings,
                                             progress=False).frames
        except (ValueError, OSError) as exc:     # ExportError is a ValueError
            entry["export_error"] = f"{type(exc).__name__}: {exc}"
            log(f"[collect] {entry['mcap']} left out of the dataset: {entry['export_error']}")
    if not any("frames" in e for e in entries):
        raise RuntimeError(f"none of the kept episodes could be exported to {dataset}")
    return write_dataset_index(dataset, settings)


@cli_main("star-collect")
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="star-collect", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output", required=True, type=Path,
                        help="output directory: new, empty, or an earlier star-collect output")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an earlier star-collect output in --output")
    parser.add_argument("--task", default="all",
                        help="'all' (every task with a scripted expert, config/experts/) or a "
                             "comma-separated list")
    parser.add_argument("--episodes", type=int, default=8, help="episodes per task")
    parser.add_argument("--seed", type=int, default=0, help="scene seed of the first episode")
    parser.add_argument("--variation-seed", type=int, default=0,
                        help="seed of the demonstrations' own variation (timing, offsets)")
    parser.add_argument("--variation-scale", type=float,
                        help="scale of that variation (default: config/experts/variation.yaml; "
                             "0: every demonstration of a scene follows the nominal plan)")
    parser.add_argument("--render-size", type=int, default=224, help="camera images, square")
    kept = parser.add_mutually_exclusive_group()
    kept.add_argument("--keep-failed", action="store_const", dest="keep", const="all",
                      default="progress",
                      help="keep episodes in which the expert completed no subtask")
    kept.add_argument("--successful-only", action="store_const", dest="keep", const="success",
                      help="keep only the episodes in which the expert completed every subtask")
    parser.add_argument("--fast", action="store_true",
                        help="run the sim as fast as the CPU allows (default: real time)")
    parser.add_argument("--disturb", action="store_true",
                        help="disturb the arms and hands off the expert's path in short windows "
                             "(seeded by --variation-seed), so the demonstrations show the way "
                             "back (DART); the recorded commands stay the expert's")
    parser.add_argument("--no-lockstep", action="store_true",
                        help="let the sim run free of the expert (default: lockstep, so the "
                             "demonstrations do not depend on the CPU)")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    if args.variation_scale is not None and not args.variation_scale >= 0:
        parser.error("--variation-scale must be >= 0")
    try:
        tasks = task_list(args.task)
        prepare_output(args.output, args.overwrite)
    except (ValueError, FileExistsError) as exc:
        parser.error(str(exc))
    force_localhost_discovery()
    claim_domain_id()
    report = collect(args.output, task=tasks, episodes=args.episodes, seed=args.seed,
                     render_size=args.render_size, keep=args.keep,
                     realtime=not args.fast, lockstep=not args.no_lockstep,
                     variation_seed=args.variation_seed, variation_scale=args.variation_scale,
                     disturb=args.disturb, overwrite=True)
    for name, rate in report["success_rate"].items():
        print(f"[collect] {name}: {rate * args.episodes:.0f} of {args.episodes} episodes succeeded")
    lost = [e for e in report["episodes"] if "error" in e or "export_error" in e]
    if lost:
        print(f"[collect] {len(lost)} episode(s) failed to record or export: see "
              f"{args.output / REPORT}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
