"""How every console script ends on a user's mistake: one line naming what is wrong, exit 2.

A user error is an exception the code raises on purpose about its input: ``ValueError`` (every
error type of the project subclasses it and names the file or parameter at fault), ``OSError``
(a file that is missing or unreadable names itself) and rclpy's parameter and name errors (a
parameter of the wrong type, a topic remapped to an invalid name). The script prints
``<prog>: error: <message>`` on stderr, on one line, and exits with :data:`USER_ERROR_EXIT`.
Anything else is a bug and keeps its traceback. ``STAR_DEBUG=1`` in the environment shows the
traceback of user errors too (for a bug that raised one of those types). SIGINT and SIGTERM
unwind the script through its cleanup and exit 128 + the signal.
"""
from __future__ import annotations

import functools
import os
import signal
import sys
from collections.abc import Callable, Sequence

USER_ERROR_EXIT = 2
DEBUG_ENV = "STAR_DEBUG"


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exception types reported as one line (rclpy's only where rclpy is installed)."""
    types: list[type[BaseException]] = [ValueError, OSError]
    try:
        from rclpy.exceptions import NameValidationException, ParameterException
    except ImportError:
        pass
    else:
        types += [ParameterException, NameValidationException]
    return tuple(types)


def debug_enabled() -> bool:
    """Whether ``STAR_DEBUG`` asks for tracebacks of user errors too."""
    return os.environ.get(DEBUG_ENV, "").strip().lower() not in ("", "0", "false", "no")


def one_line(exc: BaseException) -> str:
    """The exception's message with its whitespace (newlines too) folded into single spaces."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def report_user_error(prog: str, exc: BaseException) -> int:
    """Print ``exc`` as ``<prog>: error: <message>`` on stderr; return the exit status."""
    print(f"{prog}: error: {one_line(exc)}", file=sys.stderr, flush=True)
    return USER_ERROR_EXIT


def cli_main(prog: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorate a console script's ``main(argv)`` so that user errors end as one line, exit 2,
    and SIGINT/SIGTERM unwind it through its cleanup (:mod:`star_msgs_py.stop_signals`): one
    line, exit 128 + the signal (its work is unfinished)."""
    def decorate(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def run(argv: Sequence[str] | None = None) -> int:
            from .stop_signals import StopRequested, StopSignals

            stop = StopSignals(prog)
            try:
                return main(argv)
            except user_error_types() as exc:
                if debug_enabled():
                    raise
                return report_user_error(prog, exc)
            except (StopRequested, KeyboardInterrupt) as exc:
                signum = getattr(exc, "signum", signal.SIGINT)
                print(f"{prog}: stopped by {signal.Signals(signum).name}", file=sys.stderr,
                      flush=True)
                return 128 + signum
            finally:
                stop.finished()
        return run
    return decorate
