"""SIGINT and SIGTERM as a clean end of a run.

:func:`signals_handled` installs handlers for the duration of a command: outside a run loop a
signal raises :class:`~master.errors.InterruptError` at once (``finally`` blocks and ``with``
statements clean up as for any exception); inside one (:func:`deferred`) it is only noted,
and the loop stops at its next communication point (:func:`pending`), so that no component
is interrupted inside a step.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from master.errors import InterruptError

_state = {"deferring": 0, "pending": None}


def _handler(signum, frame) -> None:
    if _state["deferring"]:
        _state["pending"] = signum
    else:
        raise InterruptError(signum)


@contextmanager
def signals_handled() -> Iterator[None]:
    """Handle SIGINT and SIGTERM as :class:`InterruptError` (main thread only; elsewhere a
    no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextmanager
def deferred() -> Iterator[None]:
    """Within this block a handled signal is only noted (see :func:`pending`)."""
    _state["deferring"] += 1
    try:
        yield
    finally:
        _state["deferring"] -= 1


def pending() -> int | None:
    """The signal noted inside :func:`deferred`, if any (and forget it)."""
    signum, _state["pending"] = _state["pending"], None
    return signum


def run_guarded(prog: str, command: Callable[[], int], user_errors: tuple[type, ...],
                kept: str) -> int:
    """Run a command-line command: one line on stderr and a non-zero exit for anything that
    goes wrong, never a traceback.

    Parameters
    ----------
    prog : str
        The program's name, first on every message.
    command : callable
        The command; returns the exit code.
    user_errors : tuple of exception types
        Printed as they are (their messages name what is wrong).
    kept : str
        What an interruption leaves behind, said after it.

    Returns
    -------
    int
        The command's exit code; 1 after an error; 130 or 143 after SIGINT or SIGTERM.
    """
    with signals_handled():
        try:
            return command()
        except InterruptError as e:
            where = f" at t={e.time:g}" if hasattr(e, "time") else ""
            print(f"{prog}: {e}{where}; {kept}", file=sys.stderr)
            return e.exit_code
        except user_errors as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 1
        except Exception as e:  # noqa: BLE001 - one line for anything, never a traceback
            print(f"{prog}: error: {type(e).__name__}: {e}", file=sys.stderr)
            return 1
