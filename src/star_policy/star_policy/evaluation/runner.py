"""Closed-loop trials: a policy node acting in the sim, episode after episode, through ROS.

Per trial: the policy is disabled (its ``enabled`` parameter), the sim is reset to the task and
the trial's seed (``/sim/reset``), the policy is enabled again (it starts afresh from
observations taken after the reset), and the trial runs for ``seconds`` of sim time or until
the episode status reports success. The outcome is the sim's final episode status; the commands
the policy sent are counted on ``ee_command``.

``lockstep=True`` (the sim waits for the policy): a trial lasts exactly ``seconds`` from the
episode start (or up to the sim time its task succeeded), and its outcome is the episode status
as of that sim time (the sim stamps when each subtask completed), however far the sim ran on
before the policy was disabled. Its command stream (:attr:`TrialRunner.last_commands`, counted
in ``commands``) is every command stamped from the episode start up to that end, whatever the
CPU: the trial is over only once the policy has permitted the sim past the end (so it has
processed every tick up to it: ``lockstep/permit``) and every command that permit lists has
arrived here; the ticks the policy takes after the end, while it is being disabled, are not the
trial's. (Deciding the end from the status alone raced with the policy's tick at the end: that
tick's commands were in one run's stream and not in the next.) Observers
(``begin(task, seed, episode_start_ns)`` before the policy is enabled, ``end(result) -> dict``
after it is disabled, merged into the trial's report) record videos and MCAPs.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from star_msgs_py import contract
from star_msgs_py.contract import POLICY_NODE_NAME, SIDES
from star_msgs_py.errors import ContractError
from star_msgs_py.lockstep_codec import Permit, decode_permit
from star_msgs_py.qos import qos_for
from star_msgs_py.stamps import stamp_to_ns

from ..simulation import SimSession, call, wait_for
from .metrics import EpisodeResult

COMMAND_KEYS = tuple(k for side in SIDES
                     for k in (f"{side}_arm/ee_command", f"{side}_hand/joint_command"))
COUNTED = "left_arm/ee_command"       # ``EpisodeResult.commands`` counts this topic
# Reliable and deep: the runner waits for the newest command a permit lists, so it must not
# lose an older one of the same topic while its executor lags (KEEP_LAST 10 could).
_COMMAND_LOG_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)


class TrialRunner:
    """Runs trials with the policy node named ``policy_node`` on the session's DDS domain."""

    def __init__(self, session: SimSession, policy_node: str = POLICY_NODE_NAME,
                 timeout_s: float = 120.0, *, lockstep: bool = False, observers: Sequence = ()):
        self.session, self.timeout_s = session, timeout_s
        self.lockstep, self.observers = lockstep, list(observers)
        self._policy = AsyncParameterClient(session.probe, policy_node)
        self._lock = threading.Lock()
        self._log: list[tuple[str, int, object]] | None = None   # (key, stamp, msg) this trial
        self._newest: dict[str, int] = {}        # key -> newest stamp received this trial
        self._permit: Permit | None = None       # the newest permit of this trial's episode
        self._epoch: int | None = None
        self.last_commands: list[tuple[str, int, object]] = []
        """The last trial's command stream: (contract key, stamp ns, message), in arrival order
        per key (lockstep: exactly the commands stamped from the episode start to its end)."""
        for key in COMMAND_KEYS:
            spec = contract.topic(key)
            session.probe.create_subscription(contract.message_class(spec.msg_type), spec.name,
                                              lambda msg, k=key: self._on_command(k, msg),
                                              _COMMAND_LOG_QOS)
        # An in-process sim in lockstep steps only on permits, so the policy's permits must
        # be waited for; with a sim elsewhere only once one of the episode arrived (it may run
        # free, with a policy that permits nothing).
        sim = session.sim
        self._permits_required = sim is not None and sim.runner.lockstep is not None
        if lockstep:
            spec = contract.topic("lockstep/permit")
            session.probe.create_subscription(contract.message_class(spec.msg_type), spec.name,
                                              self._on_permit, qos_for(spec))

    def _on_command(self, key: str, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        with self._lock:
            if self._log is not None:
                self._log.append((key, stamp, msg))
                self._newest[key] = max(self._newest.get(key, -1), stamp)

    def _on_permit(self, msg) -> None:
        try:
            permit = decode_permit(msg)
        except ContractError:
            return                                # the sim warns about bad permits
        with self._lock:
            if permit.epoch_ns == self._epoch and (self._permit is None
                                                   or permit.until_ns >= self._permit.until_ns):
                self._permit = permit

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
        epoch = start.episode_start_ns
        for observer in self.observers:
            observer.begin(task, seed, epoch)
        with self._lock:
            self._log, self._newest = [], {}
            self._epoch, self._permit = epoch, None
        wall = time.monotonic()
        self.enable(True)
        t0 = epoch if self.lockstep else self.session.now_ns()
        end = t0 + int(seconds * 1e9)
        if self.lockstep:
            cutoff: list[int] = []
            wait_for(lambda: self._lockstep_end(epoch, end, cutoff),
                     self.timeout_s + seconds * 20, f"{seconds:g} s of sim time")
            wait_for(lambda: self._settled(cutoff[0]), self.timeout_s,
                     f"the policy's permit past the trial's end ({cutoff[0] / 1e9:.3f} s) and "
                     "the commands it lists")
        else:
            wait_for(lambda: self._over(epoch, end), self.timeout_s + seconds * 20,
                     f"{seconds:g} s of sim time")
        self.enable(False)
        status = self.session.status
        with self._lock:
            log, self._log = self._log, None
        if self.lockstep:
            status = status.as_of(cutoff[0])
            log = [c for c in log if epoch <= c[1] <= cutoff[0]]
            sim_ns = cutoff[0] - t0
        else:
            sim_ns = self.session.now_ns() - t0
        self.last_commands = log
        commands = sum(1 for key, _, _ in log if key == COUNTED)
        result = EpisodeResult(status, sim_ns / 1e9, time.monotonic() - wall, commands)
        for observer in self.observers:
            result.extra.update(observer.end(result) or {})
        return result

    def _over(self, episode_start_ns: int, end_ns: int) -> bool:
        """Free-running: the trial's sim time is up, or its task succeeded."""
        status = self.session.status
        ours = status is not None and status.episode_start_ns == episode_start_ns
        return self.session.now_ns() >= end_ns or (ours and status.success)

    def _lockstep_end(self, episode_start_ns: int, end_ns: int, cutoff: list[int]) -> bool:
        """Lockstep: whether the trial's end is known, from a status stamped at or after it
        (the status as of the end is then known); puts that end in ``cutoff``: ``end_ns``, or
        the sim time the task succeeded (from the sim's completion stamps) if before."""
        status = self.session.status
        if status is None or status.episode_start_ns != episode_start_ns:
            return False
        reached = status.as_of(end_ns)
        if reached.success:
            done = [t for t in reached.completed_ns if t >= 0]
            cutoff.append(max(done) if done else min(status.stamp_ns, end_ns))
            return True
        if status.stamp_ns >= end_ns:
            cutoff.append(end_ns)
            return True
        return False

    def _settled(self, cutoff_ns: int) -> bool:
        """The policy has processed every tick up to ``cutoff_ns``: it permitted the sim past it
        (a permit's end is its first unprocessed tick, commands go out before the permit), and
        the newest command of each topic that permit lists has arrived (each topic arrives in
        order, so every earlier one has too)."""
        with self._lock:
            permit = self._permit
            if permit is None and not self._permits_required:
                return True
            return (permit is not None and permit.until_ns > cutoff_ns
                    and all(self._newest.get(k, -1) >= s for k, s in permit.commands.items()))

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
