"""Lockstep for a participant that answers at once (the scripted expert): demonstrations that
do not depend on the CPU.

The sim stands still where the newest permit ends and announces each hold (its time, the
stamps it published; ``star_msgs_py.lockstep_codec``). The expert acts on the episode's control
ticks ``T_k = epoch + round(k / rate)`` in order, each once the sim stands at or past it and
every announced sample the expert reads has arrived, and then permits the sim up to the next
tick, naming the commands it sent so the sim applies them first. Its commands so land on the
same physics steps as a policy node's in lockstep evaluation (same grid), which is what lets a
replay of the recording reproduce the demonstration exactly.
"""
from __future__ import annotations

from star_msgs_py.lockstep_codec import Permit, SimHold


class GridTicker:
    """Which ticks are due and what to permit; no ROS, one caller thread."""

    def __init__(self, rate_hz: float, reads: tuple[str, ...], commands: tuple[str, ...]):
        self.period_ns = 1e9 / rate_hz
        self.reads, self.commands = reads, commands
        self.hold: SimHold | None = None
        self.episode: tuple[int, int] | None = None    # SimHold.episode being followed
        self._k = 0
        self._sent: dict[str, int] = {}

    @property
    def epoch(self) -> int | None:
        """The followed episode's start (ns)."""
        return None if self.episode is None else self.episode[1]

    def tick_ns(self, k: int) -> int:
        return int(self.epoch + round(k * self.period_ns))

    def follow(self, hold: SimHold) -> None:
        """The sim's newest hold; one of a new episode starts the grid there."""
        self.hold = hold
        if hold.episode != self.episode:
            self.episode, self._k, self._sent = hold.episode, 0, {}
            while self.tick_ns(self._k) < hold.time_ns:
                self._k += 1

    def due(self, received: dict[str, int]) -> int | None:
        """The next tick (ns) if the sim stands at or past it and every announced sample of the
        streams read (contract key -> newest stamp ``received``) has arrived, else None."""
        hold = self.hold
        if hold is None or self.epoch is None or hold.time_ns < self.tick_ns(self._k):
            return None
        if any(received.get(k, -1) < t for k, t in hold.stamps.items() if k in self.reads):
            return None
        return self.tick_ns(self._k)

    def done(self, sent_commands: bool) -> Permit:
        """The due tick was processed (``sent_commands``: commands stamped with it went out);
        the permit up to the next tick."""
        if sent_commands:
            self._sent = dict.fromkeys(self.commands, self.tick_ns(self._k))
        self._k += 1
        return Permit(self.episode[0], self.epoch, self.tick_ns(self._k), dict(self._sent))
