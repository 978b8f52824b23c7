"""The inference worker: a thread that runs the model off the executor, always on the newest
complete observation.

It waits until the controller wants a chunk (woken by :meth:`notify` on each new observation,
or by a short poll), takes a snapshot, runs ``infer`` on it (the model reads its observation, the
replay policy also its time) and delivers the result. Problems (an
incomplete observation, a refused chunk, an exception from the model) go to ``report(kind,
text)`` for the node to log, throttled; the worker keeps going. Driven (lockstep): it only runs
the snapshots handed to :meth:`submit`, delivers each as of the sim time given with it, and
calls ``on_done(snapshot)`` after each.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from .controller import PolicyController
from .observations import Snapshot

_POLL_S = 0.005


class InferenceWorker:
    """Background thread: controller.request -> infer -> controller.deliver."""

    def __init__(self, controller: PolicyController, infer: Callable[[Snapshot], np.ndarray],
                 clock_ns: Callable[[], int], report: Callable[[str, str], None],
                 on_done: Callable[[Snapshot], None] | None = None):
        self.controller, self.infer, self.clock_ns, self.report = controller, infer, clock_ns, report
        self.on_done = on_done                  # set: driven by submit() (lockstep)
        self.inference_s: deque[float] = deque(maxlen=10_000)   # wall time of each model call
        self._submitted: deque[tuple[Snapshot, int]] = deque()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="star-policy-infer", daemon=True)

    def start(self) -> "InferenceWorker":
        self._thread.start()
        return self

    def notify(self) -> None:
        """A new observation arrived."""
        self._wake.set()

    def submit(self, snapshot: Snapshot, done_ns: int) -> None:
        """Driven mode: infer from ``snapshot``, delivered as of node time ``done_ns``."""
        self._submitted.append((snapshot, done_ns))
        self._wake.set()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=10.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.on_done is not None:
                if self._submitted:
                    snapshot, done_ns = self._submitted.popleft()
                    self.run_once(snapshot, done_ns)
                    self.on_done(snapshot)
                else:
                    self._wake.wait(_POLL_S * 20)
                    self._wake.clear()
                continue
            wanted = self.controller.request(self.clock_ns())
            if not isinstance(wanted, Snapshot):
                if wanted:                       # a chunk is wanted, the observation is not there
                    self.report("observation", "no chunk without a complete observation: "
                                + "; ".join(wanted))
                self._wake.wait(_POLL_S)
                self._wake.clear()
                continue
            self.run_once(wanted)

    def run_once(self, snapshot: Snapshot, done_ns: int | None = None) -> None:
        """Infer and deliver; ``done_ns`` (lockstep) stands for the clock at delivery."""
        start = time.perf_counter()
        try:
            chunk = self.infer(snapshot)
        except Exception as exc:                 # the model must never take the node down
            self.controller.refuse(self.clock_ns() if done_ns is None else done_ns)
            self.report("inference", f"{type(exc).__name__}: {exc}")
            return
        self.inference_s.append(time.perf_counter() - start)
        problem = self.controller.deliver(chunk, snapshot,
                                          self.clock_ns() if done_ns is None else done_ns)
        if problem is not None:
            self.report("chunk", f"refused, holding the last command: {problem}")
