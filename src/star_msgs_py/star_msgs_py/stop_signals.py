"""SIGTERM and SIGINT stop every console script promptly, with its files sealed.

``kill``, ``timeout``, systemd and launch systems send SIGTERM; Ctrl-C sends SIGINT. Python
dies on SIGTERM without running ``finally`` blocks (an episode file left unsealed, a
``.partial`` export left behind), and rclpy's own handlers shut the ROS context down under the
node's threads. :class:`StopSignals` treats both signals alike: the first raises
:class:`StopRequested` in the main thread (where Python runs signal handlers), so the script
unwinds through its cleanup (nodes destroyed, recorders sealed), and arms a deadline: cleanup
still running ``grace_s`` later is cut short with one line and exit status 128 + the signal
(``star-recover`` seals an episode cut short). A second signal exits at once. While
:meth:`StopSignals.deferred` is active (nodes being built) the first signal waits for the
block's end, so no half-built node is left with its threads running into interpreter exit.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
GRACE_S = 5.0


class StopRequested(BaseException):
    """Raised in the main thread by the first SIGINT/SIGTERM (a BaseException, like
    KeyboardInterrupt: ``except Exception`` in callbacks does not swallow it)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopSignals:
    """Install the handlers (main thread only); :meth:`unwinding` once cleanup has begun,
    :meth:`finished` when it is done."""

    def __init__(self, prog: str, grace_s: float = GRACE_S):
        self.prog, self.grace_s = prog, grace_s
        self.signum: int | None = None
        self._raise = True
        self._deferring = False
        self._done = threading.Event()
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:              # a second signal: no more waiting
            self._exit(signum, "a second signal")
        self.signum = signum
        threading.Thread(target=self._deadline, daemon=True, name="star-stop-deadline").start()
        if self._raise and not self._deferring:
            raise StopRequested(signum)

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """A first signal inside the block is raised when the block ends (the deadline runs
        from the signal). For building nodes: a node whose constructor has started threads
        (the sim's physics and render loops) but not returned cannot be destroyed, and its
        threads would still run in C code when the interpreter exits (a segfault)."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False
        if self.signum is not None and self._raise:
            raise StopRequested(self.signum)

    def unwinding(self) -> None:
        """Cleanup has begun: a first signal from now on only arms the deadline (raising
        inside the cleanup would cut it short)."""
        self._raise = False

    def finished(self) -> None:
        """Cleanup is done: the deadline will not fire, and the handlers that were installed
        before are back (a main run inside a test leaves pytest's Ctrl-C alone)."""
        self._done.set()
        for sig, handler in self._previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        self._previous = {}

    @property
    def exit_status(self) -> int:
        """128 + the signal that stopped the script, 0 if none did."""
        return 0 if self.signum is None else 128 + self.signum

    def _deadline(self) -> None:
        if not self._done.wait(self.grace_s):
            self._exit(self.signum, f"cleanup still running {self.grace_s:g} s after it")

    def _exit(self, signum: int, why: str) -> None:
        name = signal.Signals(signum).name
        print(f"{self.prog}: stopping on {name}: {why}; exiting now (an episode file left "
              f"unfinished is sealed by star-recover)", file=sys.stderr, flush=True)
        os._exit(128 + signum)
