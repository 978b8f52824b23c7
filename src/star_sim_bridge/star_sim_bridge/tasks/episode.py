"""The subtask detectors of one episode: latched, in the paper's order, sequential or not."""
from __future__ import annotations

import mujoco

from star_msgs_py.episode_codec import EpisodeStatus

from .predicates import SceneQuery, evaluate
from .spec import TaskSpec


class EpisodeTracker:
    """Watches a task's subtasks; a completed subtask stays completed until the next reset.

    For a sequential task (paper: earbud, books, postcard) subtask i completes only once every
    earlier subtask has; otherwise (multi-object grasping) each subtask counts on its own.
    Success means every subtask completed.
    """

    def __init__(self, spec: TaskSpec, query: SceneQuery):
        self.spec = spec
        self.query = query
        self.seed = 0
        self.start_ns = 0
        self.completed = [False] * len(spec.subtasks)
        self.completed_ns = [-1] * len(spec.subtasks)

    def start(self, data: mujoco.MjData, seed: int, start_ns: int) -> None:
        self.query.start_episode(data)
        self.seed, self.start_ns = seed, start_ns
        self.completed = [False] * len(self.spec.subtasks)
        self.completed_ns = [-1] * len(self.spec.subtasks)

    def update(self, data: mujoco.MjData, now_ns: int = 0) -> bool:
        """Check the not yet completed subtasks (at sim time ``now_ns``); True when one
        completed now."""
        self.query.update(data)
        changed = False
        for i, subtask in enumerate(self.spec.subtasks):
            if self.completed[i]:
                continue
            if self.spec.sequential and not all(self.completed[:i]):
                break
            condition = {k: v for k, v in subtask.items() if k != "name"}
            if evaluate(self.query, condition):
                self.completed[i] = changed = True
                self.completed_ns[i] = int(now_ns)
        return changed

    @property
    def success(self) -> bool:
        return all(self.completed)

    def status(self, stamp_ns: int) -> EpisodeStatus:
        return EpisodeStatus(task=self.spec.name, seed=self.seed,
                             subtasks=self.spec.subtask_names, completed=tuple(self.completed),
                             success=self.success, episode_start_ns=self.start_ns,
                             stamp_ns=stamp_ns, completed_ns=tuple(self.completed_ns))
