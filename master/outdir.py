"""One run per output folder.

:func:`claimed` takes an exclusive lock on ``DIR/.lock`` (``fcntl.flock``, released by the
kernel when the process ends, however it ends) holding the holder's pid and command. A folder
that holds a previous run is refused unless ``overwrite``; then the previous run's files are
removed before the new run writes anything, so a reader never sees a mix. Only the files the
command writes are removed: a folder with any other file in it is refused.
"""

from __future__ import annotations

import fcntl
import fnmatch
import os
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from master.errors import ConfigurationError

LOCK = ".lock"


@contextmanager
def claimed(out: str | os.PathLike, outputs: list[str], overwrite: bool = False,
            option: str = "--out", resume: bool = False) -> Iterator[Path]:
    """Lock ``out`` for this run and clear the previous run's ``outputs`` (glob patterns);
    with ``resume``, keep them (a command that continues its previous run).

    Raises
    ------
    ConfigurationError
        If ``out`` is empty or an existing file, cannot be created, is locked by another run
        (naming it), holds a previous run without ``overwrite``, or holds files that are not
        this command's outputs.
    """
    if not str(out).strip():
        raise ConfigurationError(f"{option} is empty; expected a folder")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"{option} {str(path)!r} is an existing file; expected a "
                                 "folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise ConfigurationError(f"{option} {str(path)!r} cannot be written: "
                                 f"{e.strerror}") from None
    acquired = False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            acquired = True
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another run"
            raise ConfigurationError(f"{option} {str(path)!r} is in use by {holder}; wait for "
                                     "it or choose another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} ({' '.join(sys.argv[:3])}, started "
                      f"{time.strftime('%Y-%m-%d %H:%M:%S')})\n".encode(), 0)
        entries = sorted(e.name for e in path.iterdir() if e.name != LOCK)
        ours = [e for e in entries if any(fnmatch.fnmatch(e, p) for p in outputs)]
        foreign = [e for e in entries if e not in ours]
        if foreign:
            raise ConfigurationError(f"{option} {str(path)!r} holds files this command did not "
                                     f"write ({', '.join(foreign[:5])}); expected an empty "
                                     "folder or a previous run's")
        if resume:
            ours = []
        if ours and not overwrite:
            raise ConfigurationError(f"{option} {str(path)!r} holds a previous run "
                                     f"({', '.join(ours[:5])}); pass --overwrite to replace it")
        for e in ours:
            target = path / e
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        yield path
    finally:
        if acquired:  # only the holder removes the lock file
            try:
                (path / LOCK).unlink()
            except OSError:
                pass
        os.close(fd)
