"""The policy node's side of star-serve: observations out, chunks back, and what to do when the
server goes away.

:class:`RemotePolicy` speaks openpi's protocol (:mod:`.protocol`) over a synchronous websocket
connection, one observation at a time. Any failure (refused or lost connection, no answer within
``timeout_s``, an error text, an answer without a (H, 64) chunk) raises :class:`ServerError`; a
connection problem also drops the connection, and the next :meth:`infer` reconnects only once
the :class:`Backoff` delay since the last failure has passed (0.5 s doubling to 8 s by default),
failing fast until then, so the caller's retry loop never hammers a dead server. On reconnect
the server's metadata must still describe the model the node was set up for.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import websockets
from websockets.sync.client import ClientConnection, connect

from ..model.policy import ChunkGuide
from ..model.preprocessing import RawObservation
from .protocol import observation_to_wire, packb, unpackb

_MODEL_KEYS = ("action_horizon", "cameras", "image_size", "use_tactile", "tactile_image_size")


class ServerError(RuntimeError):
    """No chunk from the server; ``connection`` is True when the connection is the problem."""

    def __init__(self, text: str, connection: bool):
        super().__init__(text)
        self.connection = connection


class Backoff:
    """Exponential reconnect delays: ``initial_s``, doubling up to ``max_s``; reset on success."""

    def __init__(self, initial_s: float = 0.5, max_s: float = 8.0):
        if not 0 < initial_s <= max_s:
            raise ValueError(f"need 0 < initial_s <= max_s, got {initial_s}, {max_s}")
        self.initial_s, self.max_s = initial_s, max_s
        self.failures = 0
        self.next_try_s = float("-inf")

    def ready(self, now_s: float) -> bool:
        return now_s >= self.next_try_s

    def failed(self, now_s: float) -> float:
        """Count a failure at ``now_s``; returns the delay before the next try."""
        delay = min(self.max_s, self.initial_s * 2.0 ** self.failures)
        self.failures += 1
        self.next_try_s = now_s + delay
        return delay

    def succeeded(self) -> None:
        self.failures, self.next_try_s = 0, float("-inf")


class RemotePolicy:
    """A star-serve server as the node's model: :meth:`infer` -> (H, 64) chunk of targets."""

    def __init__(self, url: str, *, token: str | None = None, timeout_s: float = 10.0,
                 backoff: Backoff | None = None,
                 on_event: Callable[[str, str], None] | None = None,
                 clock_s: Callable[[], float] = time.monotonic):
        if not url.startswith(("ws://", "wss://")):
            raise ValueError(f"server must be a ws:// or wss:// URL, got {url!r}")
        self.url, self.token, self.timeout_s = url, token or None, timeout_s
        self.backoff = backoff or Backoff()
        self.on_event = on_event or (lambda kind, text: None)
        self.clock_s = clock_s
        self.metadata: dict | None = None       # the first server's: what the node was set up for
        self.last_timing: dict = {}             # server_timing + policy_timing of the last answer
        self.reconnects = 0
        self._ws: ClientConnection | None = None
        self._lost: str | None = None           # why the connection is down (after it was up)
        self._lock = threading.Lock()

    @property
    def connected(self) -> bool:
        return self._ws is not None

    def connect(self) -> dict:
        """Connect now (no back-off); returns the server's metadata. Raises :class:`ServerError`."""
        with self._lock:
            self._connect()
            return dict(self.metadata)

    def infer(self, obs: RawObservation, *, seed: int | None = None,
              num_steps: int | None = None, rtc: ChunkGuide | None = None) -> np.ndarray:
        with self._lock:
            if self._ws is None:
                now = self.clock_s()
                if not self.backoff.ready(now):
                    raise ServerError(f"{self.url} unreachable ({self._lost}); next try in "
                                      f"{self.backoff.next_try_s - now:.1f} s", True)
                self._connect()
            try:
                self._ws.send(packb(observation_to_wire(obs, seed=seed, num_steps=num_steps,
                                                        rtc=rtc)))
                reply = self._ws.recv(timeout=self.timeout_s)
            except TimeoutError:
                self._drop(f"no answer within {self.timeout_s:g} s")
            except (websockets.ConnectionClosed, OSError) as exc:
                self._drop(f"connection lost: {_why(exc)}")
            return self._chunk(reply)

    def close(self) -> None:
        with self._lock:
            if self._ws is not None:
                self._ws.close()
                self._ws = None

    # -- internals (under the lock) -----------------------------------------------------------
    def _connect(self) -> None:
        headers = {"Authorization": f"Api-Key {self.token}"} if self.token else None
        try:
            ws = connect(self.url, compression=None, max_size=None, additional_headers=headers,
                         open_timeout=self.timeout_s, legacy=True)   # legacy: no `with` block
            try:
                metadata = unpackb(ws.recv(timeout=self.timeout_s))
            except BaseException:
                ws.close()
                raise
        except Exception as exc:               # refused, 401, timeout, garbage
            self._fail(f"cannot connect: {_why(exc)}")
        if not isinstance(metadata, dict):
            ws.close()
            self._fail("the server's first message is not its metadata dict")
        if self.metadata is not None:
            changed = [k for k in _MODEL_KEYS if metadata.get(k) != self.metadata.get(k)]
            if changed:
                ws.close()
                self._fail(f"the server now serves another model (differs in {changed})")
        first, self.metadata = self.metadata is None, self.metadata or metadata
        self._ws = ws
        if not first:
            self.reconnects += 1
            self.on_event("reconnected", f"reconnected to {self.url} after "
                          f"{self.backoff.failures} failed tries")
        self.backoff.succeeded()
        self._lost = None

    def _fail(self, why: str):
        delay = self.backoff.failed(self.clock_s())
        self._lost = why
        raise ServerError(f"{self.url}: {why}; next try in {delay:.1f} s", True)

    def _drop(self, why: str):
        ws, self._ws = self._ws, None
        if ws is not None:
            ws.close()
        self.on_event("lost", f"{self.url}: {why}")
        self._fail(why)

    def _chunk(self, reply) -> np.ndarray:
        if isinstance(reply, str):
            raise ServerError(f"the server refused the observation: {reply}", False)
        try:
            answer = unpackb(reply)
            actions = np.array(answer["actions"], dtype=np.float32)
        except Exception as exc:
            raise ServerError(f"unusable answer: {type(exc).__name__}: {exc}", False) from exc
        horizon = self.metadata["action_horizon"]
        if actions.shape != (horizon, 64):
            raise ServerError(f"answer's actions have shape {actions.shape}, want ({horizon}, 64)",
                              False)
        self.last_timing = {**answer.get("policy_timing", {}),
                            **{f"server_{k}": v for k, v in answer.get("server_timing", {}).items()}}
        return actions


def _why(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text != type(exc).__name__ else text
