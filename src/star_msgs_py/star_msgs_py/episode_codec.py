"""Episode status (task, seed, subtasks done, success) <-> diagnostic_msgs/DiagnosticArray.

A standard, stamped message with typed key/value pairs, so rosbag2, Foxglove and rqt read it
and nothing needs a custom interface package. One DiagnosticStatus per message: ``name`` is
``"episode"``, ``hardware_id`` the task, ``message`` ``"success"`` or ``"running"``; its values
are ``task``, ``seed``, ``episode_start_ns``, ``success`` and one ``subtask/<name>`` = ``"1"`` or
``"0"`` per subtask, in the task's subtask order; where the sim knows when each completed, one
``subtask_ns/<name>`` per subtask (sim time, ``-1`` while not completed).

Task completion rate is the paper's: the fraction of subtasks completed.
"""
from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .errors import FieldError, ShapeError
from .stamps import ns_to_stamp, stamp_to_ns

_SUBTASK_PREFIX = "subtask/"
_TIME_PREFIX = "subtask_ns/"


@dataclass(frozen=True)
class EpisodeStatus:
    """State of one simulated episode; ``completed[i]`` says whether ``subtasks[i]`` is done."""

    task: str
    seed: int
    subtasks: tuple[str, ...]
    completed: tuple[bool, ...]
    success: bool
    episode_start_ns: int = 0
    stamp_ns: int = 0
    completed_ns: tuple[int, ...] = ()   # sim time each subtask completed (-1: not); () unknown

    def __post_init__(self) -> None:
        if len(self.subtasks) != len(self.completed):
            raise ShapeError(f"{len(self.subtasks)} subtasks but {len(self.completed)} flags")
        if self.completed_ns and len(self.completed_ns) != len(self.subtasks):
            raise ShapeError(f"{len(self.subtasks)} subtasks but {len(self.completed_ns)} times")
        if not self.subtasks:
            raise ShapeError("an episode needs at least one subtask")

    @property
    def task_completion_rate(self) -> float:
        """Completed subtasks over all subtasks (paper: TCR)."""
        return sum(self.completed) / len(self.subtasks)

    def as_of(self, time_ns: int) -> "EpisodeStatus":
        """The status as it was at sim time ``time_ns`` (needs ``completed_ns``; without it the
        status itself): what a trial of fixed length achieved, however far the sim ran on."""
        if not self.completed_ns:
            return self
        done = tuple(c and 0 <= t <= time_ns for c, t in zip(self.completed, self.completed_ns))
        return EpisodeStatus(self.task, self.seed, self.subtasks, done, all(done),
                             self.episode_start_ns, min(self.stamp_ns, time_ns),
                             tuple(t if d else -1 for d, t in zip(done, self.completed_ns)))

    @property
    def sequence(self) -> str:
        """The subtask completion sequence as the paper writes it, e.g. ``"01011111"``."""
        return "".join("1" if done else "0" for done in self.completed)


def encode_episode_status(status: EpisodeStatus) -> DiagnosticArray:
    """A DiagnosticArray stamped ``status.stamp_ns`` carrying the episode status."""
    values = [KeyValue(key="task", value=status.task), KeyValue(key="seed", value=str(status.seed)),
              KeyValue(key="episode_start_ns", value=str(status.episode_start_ns)),
              KeyValue(key="success", value="1" if status.success else "0")]
    values += [KeyValue(key=_SUBTASK_PREFIX + name, value="1" if done else "0")
               for name, done in zip(status.subtasks, status.completed)]
    values += [KeyValue(key=_TIME_PREFIX + name, value=str(int(t)))
               for name, t in zip(status.subtasks, status.completed_ns)]
    entry = DiagnosticStatus(level=DiagnosticStatus.OK, name="episode",
                             message="success" if status.success else "running",
                             hardware_id=status.task, values=values)
    msg = DiagnosticArray(status=[entry])
    msg.header.stamp = ns_to_stamp(status.stamp_ns)
    return msg


def decode_episode_status(msg: DiagnosticArray) -> EpisodeStatus:
    """The EpisodeStatus of a message made by :func:`encode_episode_status`; anything else raises."""
    entries = [s for s in msg.status if s.name == "episode"]
    if len(entries) != 1:
        raise FieldError(f"episode status needs exactly one DiagnosticStatus named 'episode', "
                         f"got {len(entries)}")
    values = {kv.key: kv.value for kv in entries[0].values}
    missing = [k for k in ("task", "seed", "episode_start_ns", "success") if k not in values]
    if missing:
        raise FieldError(f"episode status lacks keys {missing}")
    subtasks = [kv for kv in entries[0].values if kv.key.startswith(_SUBTASK_PREFIX)]
    flags = {"1": True, "0": False}
    bad = [kv.key for kv in subtasks if kv.value not in flags]
    if bad or values["success"] not in flags:
        raise FieldError(f"episode status flags must be '0' or '1': {bad or ['success']}")
    try:
        seed, start = int(values["seed"]), int(values["episode_start_ns"])
        times = tuple(int(values[_TIME_PREFIX + kv.key[len(_SUBTASK_PREFIX):]]) for kv in subtasks
                      if _TIME_PREFIX + kv.key[len(_SUBTASK_PREFIX):] in values)
    except ValueError as exc:
        raise FieldError(f"episode status has a non-integer seed, start or time: {exc}") from None
    return EpisodeStatus(task=values["task"], seed=seed,
                         subtasks=tuple(kv.key[len(_SUBTASK_PREFIX):] for kv in subtasks),
                         completed=tuple(flags[kv.value] for kv in subtasks),
                         success=flags[values["success"]], episode_start_ns=start,
                         stamp_ns=stamp_to_ns(msg.header.stamp), completed_ns=times)
