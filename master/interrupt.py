"""SIGINT and SIGTERM as a clean end of a run.

:func:`signals_handled` installs handlers for the duration of a command: outside a run loop a
signal raises :class:`~master.errors.InterruptError` at once (``finally`` blocks and ``with``
statements clean up as for any exception); inside one (:func:`deferred`) it is only noted,
and the loop stops at its next communication point (:func:`pending`), so that no component
is interrupted inside a step. Every signal is also noted when it raises, so that one a
library swallows is raised again at the next :func:`check`.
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
    # noted in every case: a library that runs the handler inside its own code and swallows
    # what it raises (Clarabel's solver checks for signals while it iterates) cannot lose it;
    # the next check (:func:`check`, a run's next communication point) raises it again
    _state["pending"] = signum
    if not _state["deferring"]:
        raise InterruptError(signum)


@contextmanager
def signals_handled() -> Iterator[None]:
    """Handle SIGINT and SIGTERM as :class:`InterruptError` (main thread only; elsewhere a
    no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    _state["pending"] = None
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
    """The signal noted since the last call, if any (and forget it)."""
    signum, _state["pending"] = _state["pending"], None
    return signum


def check() -> None:
    """Raise :class:`InterruptError` for a signal noted and not yet raised to the end (one
    that a library swallowed)."""
    signum = pending()
    if signum is not None:
        raise InterruptError(signum)


def from_the_first_line(prog: str, main: Callable[[], int]) -> int:
    """A command line's ``main`` with a Ctrl-C before :func:`run_guarded` installs its
    handlers (while the arguments are parsed) ending it as one as well: one line, exit 130,
    no traceback (nothing has started; SIGTERM's default there ends the process with 143).

    Parameters
    ----------
    prog : str
        The program's name, first on the message.
    main : callable
        Parses the arguments and runs the command through :func:`run_guarded`.
    """
    try:
        return main()
    except KeyboardInterrupt:
        print(f"{prog}: interrupted (SIGINT); nothing was changed", file=sys.stderr)
        return 128 + signal.SIGINT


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
            code = command()
            check()  # a signal swallowed on the way, after the command's last check
            return code
        except InterruptError as e:
            pending()  # raised to the end: forgotten
            where = f" at t={e.time:g}" if hasattr(e, "time") else ""
            print(f"{prog}: {e}{where}; {kept}", file=sys.stderr)
            return e.exit_code
        except user_errors as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return 1
        except Exception as e:  # noqa: BLE001 - one line for anything, never a traceback
            print(f"{prog}: error: {type(e).__name__}: {e}", file=sys.stderr)
            return 1
