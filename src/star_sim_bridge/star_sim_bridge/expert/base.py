"""What every scripted expert is to the node that plays it, and retries.

An :class:`Expert` answers each observation with a 64-dim absolute action and says when it is
done. :class:`Attempts` plays one script per attempt and, when an attempt ends without the
task's goal holding, builds the next from what the robot and the scene are now (an operator
would try again after a slip), up to a limit.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from .script import Observation, Script


class NoExpertError(ValueError):
    """The expert has no plan for this task (or the plan's configuration is incomplete)."""


class Expert(Protocol):
    def action(self, obs: Observation) -> np.ndarray: ...

    @property
    def done(self) -> bool: ...

    @property
    def phase(self) -> str: ...


class Attempts:
    """``make(obs, k, start)`` builds attempt k (0, 1, ...) from the observation it starts at and
    the command (64,) it starts from (the measured state for the first, then the last command);
    after each, ``succeeded(obs)`` decides whether to stop."""

    def __init__(self, make: Callable[[Observation, int, np.ndarray], Script],
                 succeeded: Callable[[Observation], bool], attempts: int):
        self.make, self.succeeded, self.attempts = make, succeeded, attempts
        self.count = 0
        self.script: Script | None = None
        self.finished = False

    @property
    def done(self) -> bool:
        return self.finished

    @property
    def phase(self) -> str:
        return "done" if self.finished or self.script is None else \
            f"attempt {self.count}: {self.script.phase}"

    def action(self, obs: Observation) -> np.ndarray:
        if self.script is None:
            self.script, self.count = self.make(obs, 0, obs.state), 1
        command = self.script.action(obs)
        if self.script.done and not self.finished:
            if self.succeeded(obs) or self.count >= self.attempts:
                self.finished = True
            else:
                self.script = self.make(obs, self.count, command.astype(np.float64))
                self.count += 1
        return command
