"""Which simulated episode a recording came from: task, seed and episode start from the recorded
``/star/episode_status`` (contract key ``episode/status``), for the export to store.

A sim recording (``star-collect``, or teleoperation of ``star-sim``) holds the sim's latched
episode status (written at the recording's start) and its 10 Hz updates. The last one names the
episode and its final subtask flags; a status of another episode stamped at or after the first
frame means the recording spans a ``/sim/reset``, which no training frame may do. Replaying the
episode (``star-eval --replay``) needs the seed to rebuild the scene and the episode start to
find the frame of each moment; a recording without status (a real robot) has no origin.
"""
from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:                 # readers of a dataset need no ROS message packages
    from star_msgs_py.episode_codec import EpisodeStatus


@dataclass(frozen=True)
class SimOrigin:
    """The sim episode of a recording, and its subtask flags as last recorded."""

    sim_task: str
    seed: int
    episode_start_ns: int
    subtasks: tuple[str, ...]
    subtask_sequence: str          # e.g. "01010000", the paper's notation

    @classmethod
    def from_statuses(cls, statuses: Iterable[EpisodeStatus], first_frame_ns: int
                      ) -> "SimOrigin | None":
        """The origin of a recording whose statuses (in recorded order) are ``statuses`` and
        whose first frame is at ``first_frame_ns``; None without statuses. Raises ValueError when
        a status of another episode is stamped at or after the first frame."""
        statuses = list(statuses)
        if not statuses:
            return None
        last = statuses[-1]
        others = [s for s in statuses if s.stamp_ns >= first_frame_ns
                  and (s.episode_start_ns, s.seed, s.task) != (last.episode_start_ns, last.seed,
                                                               last.task)]
        if others:
            raise ValueError(
                f"the recording spans a sim reset: episode {others[0].task} seed {others[0].seed} "
                f"(started {others[0].episode_start_ns} ns) is reported at "
                f"{others[0].stamp_ns} ns, after the first frame, and the recording ends in "
                f"{last.task} seed {last.seed} (started {last.episode_start_ns} ns)")
        return cls(last.task, last.seed, last.episode_start_ns, last.subtasks, last.sequence)

    def attributes(self) -> dict[str, str | int]:
        """HDF5 attributes (``subtasks`` as a JSON list)."""
        return {"sim_task": self.sim_task, "seed": int(self.seed),
                "episode_start_ns": int(self.episode_start_ns),
                "subtasks": json.dumps(list(self.subtasks)),
                "subtask_sequence": self.subtask_sequence}

    @classmethod
    def from_attributes(cls, attrs: Mapping) -> "SimOrigin | None":
        """The origin stored in an episode file's attributes, or None (not a sim recording)."""
        if "seed" not in attrs:
            return None
        return cls(str(attrs["sim_task"]), int(attrs["seed"]), int(attrs["episode_start_ns"]),
                   tuple(json.loads(str(attrs["subtasks"]))), str(attrs["subtask_sequence"]))

    def index_entry(self) -> dict[str, str | int | list[str]]:
        """The keys of this episode's entry in dataset.json."""
        return {"sim_task": self.sim_task, "seed": int(self.seed),
                "episode_start_ns": int(self.episode_start_ns), "subtasks": list(self.subtasks),
                "subtask_sequence": self.subtask_sequence}
