"""Replay evaluation (``star-eval --replay DATASET``): the recorded demonstrations, fed back
through the policy node, must reach what the demonstrator reached.

Each trial resets the sim to a dataset episode's task and seed and runs the policy node with
``replay_dataset`` (:mod:`star_policy.control.replay`: the recorded chunk of that seed for every
observation, through normalization, ``to_absolute``, chunk execution with latency skipping and
the safety limits), as long as the recording lasted since its episode start. The trial agrees
when the sim's final subtask sequence equals the one recorded with the episode (its last
``/star/episode_status``, exported as ``subtask_sequence``). Disagreement means the path from
recording to command is not exact (or the sim is not repeatable); the report says which seeds.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from rclpy.parameter import Parameter

from ..control.replay import load_replay_episodes
from ..simulation import SIM_TIME, SimSession
from .cli import policy_summary
from .metrics import EpisodeResult, summarize
from .runner import TrialRunner


@dataclass(frozen=True)
class ReplayTrial:
    """One episode to replay: which, for how long (sim s from its start), what it reached."""

    task: str
    seed: int
    seconds: float
    expected: str             # the recorded final subtask sequence, e.g. "01010000"


def replay_trials(dataset: str | Path, task: str | None = None,
                  seeds: Sequence[int] | None = None, seconds: float | None = None
                  ) -> list[ReplayTrial]:
    """The dataset's sim episodes (of ``task``: one, a comma-separated list or ``all``; of
    ``seeds`` when given), ordered by task and seed; ``seconds`` overrides each recording's own
    length."""
    episodes = load_replay_episodes(dataset)
    tasks = None if task in (None, "all") else {t.strip() for t in task.split(",")}
    chosen = [e for (t, s), e in sorted(episodes.items())
              if (tasks is None or t in tasks) and (seeds is None or s in seeds)]
    if not chosen:
        raise ValueError(f"{dataset} has no sim episode of task {task or 'any'}"
                         f"{'' if seeds is None else f' with seeds {list(seeds)}'}")
    return [ReplayTrial(e.origin.sim_task, e.origin.seed,
                        e.end_s if seconds is None else seconds, e.origin.subtask_sequence)
            for e in chosen]


def evaluate_replay(dataset: str | Path, trials: Sequence[ReplayTrial], *, realtime: bool = False,
                    render_size: int = 224, policy_parameters: dict | None = None,
                    lockstep: bool = True, latency_s: float = 0.1, video_dir: Path | None = None,
                    mcap_dir: Path | None = None, log: Callable[[str], None] = print) -> dict:
    """Run the replay trials in an in-process sim (lockstep by default, as ``star-eval``); the
    summary (``metrics.summarize``) plus the agreement with the recorded sequences and the policy
    node's counters. ``video_dir``/``mcap_dir``: an MP4 / the MCAP of every trial."""
    from ..infer_node import PolicyNode
    from .recording import TrialRecorder
    from .video import TrialVideo

    params = dict(policy_parameters or {})
    if lockstep:
        params.update({"lockstep.enabled": True, "lockstep.latency_s": float(latency_s)})
    results: list[EpisodeResult] = []
    with SimSession(task=trials[0].task, seed=trials[0].seed, realtime=realtime,
                    render_size=render_size, lockstep=lockstep) as session:
        policy = session.add(PolicyNode(context=session.context, parameter_overrides=[
            SIM_TIME, Parameter("replay_dataset", value=str(dataset)),
            Parameter("enabled", value=False), *(Parameter(k, value=v) for k, v in params.items())]))
        observers = []
        if video_dir is not None:
            observers.append(session.add(TrialVideo(video_dir, context=session.context)))
        if mcap_dir is not None:
            observers.append(TrialRecorder(session, mcap_dir, keep_all=True))
        runner = TrialRunner(session, lockstep=lockstep, observers=observers)
        for k, trial in enumerate(trials):
            result = runner.trial(trial.task, trial.seed, trial.seconds)
            results.append(result)
            got = result.status.sequence
            log(f"[eval] replay {k + 1}/{len(trials)} {trial.task} seed {trial.seed}: subtasks "
                f"{got}, recorded {trial.expected}: {'same' if got == trial.expected else 'DIFFERENT'}"
                f" ({result.sim_s:.1f} sim s in {result.wall_s:.1f} s)")
        report = summarize(results)
        report["policy"] = policy_summary(policy, None, params)
        report["policy"]["replayed_chunks"] = {f"{t} seed {s}": n
                                               for (t, s), n in policy.replay.served.items()}
    same = [r.status.sequence == t.expected for r, t in zip(results, trials)]
    report["replay"] = {
        "dataset": str(dataset), "agreement": sum(same) / len(same), "agreeing": sum(same),
        "trials": len(same),
        "different": [{"task": t.task, "seed": t.seed, "recorded": t.expected,
                       "replayed": r.status.sequence}
                      for r, t, ok in zip(results, trials, same) if not ok]}
    report["setup"] = {"realtime": realtime, "render_size": render_size, "lockstep": lockstep,
                       "latency_s": latency_s if lockstep else None}
    return report
