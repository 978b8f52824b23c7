"""The paper's metrics (Sec. V) over evaluation episodes, from the sim's episode status.

* success rate (SR): successful trials / trials;
* task completion rate (TCR): completed subtasks / subtasks, over all trials (for one task:
  the mean of each trial's ``EpisodeStatus.task_completion_rate``); sequential tasks count a
  subtask only after the previous one (the sim's detectors already do).
"""
from __future__ import annotations

import math

from collections.abc import Sequence
from dataclasses import dataclass, field

from star_msgs_py.episode_codec import EpisodeStatus


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation trial: its final status and how the policy ran in it."""

    status: EpisodeStatus
    sim_s: float                 # simulated seconds the policy acted
    wall_s: float
    commands: int                # ee_command messages of one arm seen during the episode
    extra: dict = field(default_factory=dict)   # what observers recorded (video, mcap paths)

    @property
    def command_rate_hz(self) -> float:
        """Commands per simulated second."""
        return self.commands / self.sim_s if self.sim_s > 0 else 0.0

    def to_dict(self) -> dict:
        s = self.status
        return {"task": s.task, "seed": s.seed, "success": s.success, "sequence": s.sequence,
                "task_completion_rate": s.task_completion_rate,
                "subtasks": dict(zip(s.subtasks, s.completed)), "sim_s": round(self.sim_s, 3),
                "wall_s": round(self.wall_s, 3), "commands": self.commands,
                "command_rate_hz": round(self.command_rate_hz, 2), **self.extra}


def wilson_interval(successes: float, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (95 % for z = 1.96) of a rate ``successes / trials``: honest at
    small counts and at 0 or 1, where the normal approximation collapses to a point."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize(results: Sequence[EpisodeResult]) -> dict:
    """SR, TCR, per-subtask completion rates and the per-episode records."""
    if not results:
        raise ValueError("no episodes to summarize")
    tasks = {r.status.task for r in results}
    subtasks = sum(len(r.status.subtasks) for r in results)
    completed = sum(sum(r.status.completed) for r in results)
    per_subtask: dict[str, float] = {}
    if len(tasks) == 1:
        names = results[0].status.subtasks
        per_subtask = {n: sum(r.status.completed[i] for r in results) / len(results)
                       for i, n in enumerate(names)}
    sim_s = sum(r.sim_s for r in results)
    return {"tasks": sorted(tasks), "episodes": len(results),
            "success_rate": sum(r.status.success for r in results) / len(results),
            "task_completion_rate": completed / subtasks,
            "subtask_completion_rates": per_subtask,
            "sim_s": round(sim_s, 3), "wall_s": round(sum(r.wall_s for r in results), 3),
            "command_rate_hz": round(sum(r.commands for r in results) / sim_s, 2) if sim_s else 0.0,
            "trials": [r.to_dict() for r in results]}

