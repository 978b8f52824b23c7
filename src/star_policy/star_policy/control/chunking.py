"""Action chunking on a fixed control grid: which command to send at each tick.

A chunk is H absolute actions anchored at the time of the observation it was computed from:
step k is the command for ``t0 + k / rate``. At each tick the newest chunk gives its step for
now (so the inference latency is skipped over, never replayed late); a chunk ends after H
steps. openpi-style replanning: a new chunk is wanted once ``replan_steps`` steps of the newest
one are due (minus the expected latency, so it arrives in time). With ``ensemble_decay`` set,
every stored chunk that covers now votes, weighted ``exp(-m * i)`` with i = 0 the oldest
(ACT's temporal ensembling); positions and joints average, quaternions average sign-aligned and
renormalized. Real-time chunking (:meth:`guide_for`): the newest chunk's actions at the
steps of the chunk about to be computed, for the model to continue it. A chunk counts only from its ``available_ns`` on (when it was delivered; in
lockstep the request tick + the target computer's latency, however early it was computed here).
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from star_msgs_py.contract import SIDES
from star_msgs_py.vectors import EE_SLICES


class ActionChunker:
    """Stores chunks and answers the command for a tick."""

    def __init__(self, rate_hz: float, horizon: int, replan_steps: int,
                 ensemble_decay: float | None = None, max_chunks: int = 16):
        if not 1 <= replan_steps <= horizon:
            raise ValueError(f"replan_steps must be in 1..{horizon}, got {replan_steps}")
        self.period_ns = 1e9 / rate_hz
        self.horizon, self.replan_steps = horizon, replan_steps
        self.ensemble_decay = ensemble_decay
        self._chunks: deque[tuple[int, np.ndarray, int]] = deque(maxlen=max_chunks)

    def clear(self) -> None:
        self._chunks.clear()

    def add(self, chunk: np.ndarray, t0_ns: int, available_ns: int | None = None) -> None:
        """Store a chunk anchored at ``t0_ns``, used for ticks from ``available_ns`` (default
        ``t0_ns``) on."""
        chunk = np.asarray(chunk, dtype=np.float32)
        if chunk.shape[0] != self.horizon:
            raise ValueError(f"a chunk has {self.horizon} steps, got {chunk.shape[0]}")
        while self._chunks and self.step(self._chunks[0][0], t0_ns) >= self.horizon:
            self._chunks.popleft()              # over before the new one starts
        self._chunks.append((int(t0_ns), chunk,
                             int(t0_ns if available_ns is None else available_ns)))

    def step(self, t0_ns: int, now_ns: int) -> int:
        """The chunk step due at ``now_ns`` for a chunk anchored at ``t0_ns``."""
        return int(np.floor((now_ns - t0_ns) / self.period_ns + 1e-6))

    def wants_chunk(self, now_ns: int, latency_ns: float = 0.0) -> bool:
        """True when there is no chunk, or the newest one's replan point (less the expected
        inference latency) has come."""
        if not self._chunks:
            return True
        t0 = self._chunks[-1][0]
        return self.step(t0, now_ns + latency_ns) >= self.replan_steps

    def guide_for(self, t0_ns: int, available_ns: float) -> tuple[np.ndarray, int, int] | None:
        """Real-time chunking for a new chunk anchored at ``t0_ns`` and expected at
        ``available_ns``: (the newest chunk's action at each new step (H, 64), its rows past
        the end repeat its last; ``frozen``: the new steps it will have executed by then;
        ``overlap``: the new steps guided toward it, ``H - replan_steps`` within what remains
        of it). None without a chunk to continue."""
        if not self._chunks:
            return None
        previous_t0, chunk, _ = self._chunks[-1]
        k0 = max(0, int(round((t0_ns - previous_t0) / self.period_ns)))
        remaining = self.horizon - k0
        if remaining <= 0:
            return None
        overlap = min(self.horizon - self.replan_steps, remaining)
        frozen = math.ceil((available_ns - t0_ns) / self.period_ns - 1e-6)
        rows = np.concatenate([chunk[k0:], np.repeat(chunk[-1:], k0, axis=0)])
        return rows, min(overlap, max(0, frozen)), overlap

    def command(self, now_ns: int) -> np.ndarray | None:
        """The command for the tick at ``now_ns``; None when no chunk covers it."""
        live = [(t0, c[k]) for t0, c, available in self._chunks
                if available <= now_ns and 0 <= (k := self.step(t0, now_ns)) < self.horizon]
        if not live:
            return None
        if self.ensemble_decay is None:
            return live[-1][1].copy()
        weights = np.exp(-self.ensemble_decay * np.arange(len(live)))
        weights /= weights.sum()
        actions = np.stack([a for _, a in live]).astype(np.float64)
        out = np.einsum("i,ij->j", weights, actions)
        for side in SIDES:
            q = slice(EE_SLICES[side].start + 3, EE_SLICES[side].stop)
            quats = actions[:, q]
            quats = np.where((quats @ quats[-1])[:, None] < 0, -quats, quats)
            mean = weights @ quats
            out[q] = mean / np.linalg.norm(mean)
        return out.astype(np.float32)
