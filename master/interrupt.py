"""SIGINT and SIGTERM as a clean end of a run.

:func:`signals_handled` installs handlers for the duration of a command: outside a run loop a
signal raises :class:`~master.errors.InterruptError` at once (``finally`` blocks and ``with``
statements clean up as for any exception); inside one (:func:`deferred`) it is only noted,
and the loop stops at its next communication point (:func:`pending`), so that no component
is interrupted inside a step.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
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
