"""Closed-loop trials: a policy node acting in the sim, episode after episode, through ROS.

Per trial: the policy is disabled (its ``enabled`` parameter), the sim is reset to the task and
the trial's seed (``/sim/reset``), the policy is enabled again (it starts afresh from
observations taken after the reset), and the trial runs for ``seconds`` of sim time or until
the episode status reports success. The outcome is the sim's final episode status; the commands
the policy sent are counted on ``ee_command``.

``lockstep=True`` (the sim waits for the policy): a trial lasts exactly ``seconds`` from the
episode start, and its outcome is the episode status as of that sim time (the sim stamps when
each subtask completed), however far the sim ran on before the policy was disabled. Observers
(``begin(task, seed, episode_start_ns)`` before the policy is enabled, ``end(result) -> dict``
after it is disabled, merged into the trial's report) record videos and MCAPs.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from star_msgs_py import contract
from star_msgs_py.contract import POLICY_NODE_NAME
from star_msgs_py.qos import subscriber_qos

from ..simulation import SimSession, call, wait_for
from .metrics import EpisodeResult


class TrialRunner:
    """Runs trials with the policy node named ``policy_node`` on the session's DDS domain."""

    def __init__(self, session: SimSession, policy_node: str = POLICY_NODE_NAME,
                 timeout_s: float = 120.0, *, lockstep: bool = False, observers: Sequence = ()):
        self.session, self.timeout_s = session, timeout_s
        self.lockstep, self.observers = lockstep, list(observers)
        self._policy = AsyncParameterClient(session.probe, policy_node)
        self._commands = 0
        self._lock = threading.Lock()
        spec = contract.topic("left_arm/ee_command")
        session.probe.create_subscription(contract.message_class(spec.msg_type), spec.name,
                                          self._count, subscriber_qos(spec))

    def _count(self, _msg) -> None:
        with self._lock:
            self._commands += 1

    def enable(self, enabled: bool) -> None:
        wait_for(self._policy.services_are_ready, self.timeout_s,
                 f"the policy node's parameter services ({POLICY_NODE_NAME})")
        results = call(self._policy.set_parameters(
            [Parameter("enabled", value=enabled)]), self.timeout_s, "enabling the policy").results
        if not results[0].successful:
            raise RuntimeError(f"the policy node refused enabled={enabled}: {results[0].reason}")

    def trial(self, task: str, seed: int, seconds: float) -> EpisodeResult:
        self.enable(False)
        start = self.session.reset(task, seed, self.timeout_s)
        for observer in self.observers:
            observer.begin(task, seed, start.episode_start_ns)
        with self._lock:
            self._commands = 0
        wall = time.monotonic()
        self.enable(True)
        t0 = start.episode_start_ns if self.lockstep else self.session.now_ns()
        end = t0 + int(seconds * 1e9)
        wait_for(lambda: self._over(start.episode_start_ns, end),
                 self.timeout_s + seconds * 20, f"{seconds:g} s of sim time")
        self.enable(False)
        status = self.session.status
        if self.lockstep:
            status = status.as_of(end)
        with self._lock:
            commands = self._commands
        sim_ns = (min(self.session.now_ns(), end) if self.lockstep else self.session.now_ns()) - t0
        result = EpisodeResult(status, sim_ns / 1e9, time.monotonic() - wall, commands)
        for observer in self.observers:
            result.extra.update(observer.end(result) or {})
        return result

    def _over(self, episode_start_ns: int, end_ns: int) -> bool:
        """The trial is over: success, or its sim time is up (lockstep: and a status stamped at
        or after the end has arrived, so the status as of the end is known)."""
        status = self.session.status
        ours = status is not None and status.episode_start_ns == episode_start_ns
        if self.lockstep:
            return ours and (status.as_of(end_ns).success or status.stamp_ns >= end_ns)
        return self.session.now_ns() >= end_ns or (ours and status.success)

    def run(self, task: str, seeds: Sequence[int], seconds: float,
            log: Callable[[str], None] = print) -> list[EpisodeResult]:
        results = []
        for k, seed in enumerate(seeds):
            result = self.trial(task, seed, seconds)
            results.append(result)
            s = result.status
            log(f"[eval] trial {k + 1}/{len(seeds)} {task} seed {seed}: subtasks {s.sequence} "
                f"(TCR {s.task_completion_rate:.2f}{', success' if s.success else ''}), "
                f"{result.sim_s:.1f} sim s in {result.wall_s:.1f} s, "
                f"{result.command_rate_hz:.1f} commands/s")
        return results
