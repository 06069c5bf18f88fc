"""One run per output folder.

:func:`claimed` takes an exclusive lock on ``DIR/.lock`` (``fcntl.flock``, released by the
kernel when the process ends, however it ends) holding the holder's pid and command. A folder
that holds a previous run is refused unless ``overwrite``; then the previous run's files are
moved aside (to a folder ``DIR/.previous-*``, renames that need no space) before the new run
writes anything, so a reader never sees a mix. They are removed when the new run succeeds;
when it fails or is interrupted (a full disk among the causes), they stay, whole, in
``DIR/previous`` beside what the failed run wrote. Only the files the command writes are
touched: a folder with any other file in it is refused. A folder the command created and
left empty (it failed or was interrupted before writing) is removed.
"""

from __future__ import annotations

import contextlib
import fcntl
import fnmatch
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from master.errors import ConfigurationError

LOCK = ".lock"
#: Where a failed run leaves the previous run's files, and where a run keeps them meanwhile
#: (a folder its SIGKILL left behind counts as a previous run's).
PREVIOUS, ASIDE = "previous", ".previous-"


@contextmanager
def claimed(out: str | os.PathLike, outputs: list[str], overwrite: bool = False,
            option: str = "--out", resume: bool = False) -> Iterator[Path]:
    """Lock ``out`` for this run and set the previous run's ``outputs`` (glob patterns; with
    their ``.part`` files, and what a failed run left in ``previous``) aside, removed when the
    run succeeds (module docstring); with ``resume``, keep them (a command that continues its
    previous run).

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
    created = not path.exists()
    if (path / LOCK).is_symlink():
        raise ConfigurationError(f"{option} {str(path)!r} holds a symbolic link {LOCK}; "
                                 "expected a folder of runs (the lock is never a link)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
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
        patterns = [*outputs, *(f"{p}.part" for p in outputs), PREVIOUS, f"{ASIDE}*"]
        ours = [e for e in entries if any(fnmatch.fnmatch(e, p) for p in patterns)]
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
        aside = _set_aside(path, ours, option)
        try:
            yield path
        except BaseException:
            if aside is not None:  # the previous result stays
                with contextlib.suppress(OSError):  # else under its hidden name
                    os.replace(aside, path / PREVIOUS)
            raise
        if aside is not None:
            shutil.rmtree(aside, ignore_errors=True)
    finally:
        if acquired:  # only the holder removes the lock file
            try:
                (path / LOCK).unlink()
                if created and not any(path.iterdir()):  # a run that wrote nothing
                    path.rmdir()
            except OSError:
                pass
        os.close(fd)


def _set_aside(path: Path, names: list[str], option: str) -> Path | None:
    """Move the previous run's ``names`` into a new ``path/.previous-*``; ``None`` for none."""
    if not names:
        return None
    try:
        aside = Path(tempfile.mkdtemp(prefix=ASIDE, dir=path))
        for name in names:
            os.replace(path / name, aside / name)
    except OSError as e:
        raise ConfigurationError(f"{option} {str(path)!r}: the previous run cannot be moved "
                                 f"aside ({e.strerror}); nothing of it was removed") from None
    return aside


@contextmanager
def replaced(target: str | os.PathLike, overwrite: bool = False, option: str = "--out",
             inputs: tuple = ()) -> Iterator[Path]:
    """A temporary name beside ``target`` to write a file to, renamed onto ``target`` when the
    block ends without an error (a reader never sees half a file; on a failure the target is
    unchanged and the temporary file removed).

    Raises
    ------
    ConfigurationError
        If ``target`` is one of ``inputs`` (whatever ``overwrite`` says), a symbolic link
        (never followed), a folder, or an existing file without ``overwrite``.
    """
    path = Path(target)
    if any(path.resolve() == Path(i).resolve() for i in inputs):
        raise ConfigurationError(f"{option} {str(path)!r} is an input of this export; name "
                                 "another file")
    if path.is_symlink():
        raise ConfigurationError(f"{option} {str(path)!r} is a symbolic link; expected a file "
                                 "to write (links are never followed)")
    if path.is_dir():
        raise ConfigurationError(f"{option} {str(path)!r} is a folder; expected a file")
    if path.exists() and not overwrite:
        raise ConfigurationError(f"{option} {str(path)!r} exists; pass --overwrite to replace "
                                 "it")
    path.parent.mkdir(parents=True, exist_ok=True)
    staged = path.with_name(f".{path.stem}.part-{os.getpid()}{path.suffix}")
    try:
        yield staged
        os.replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)



def scratch(prefix: str) -> str:
    """A new temporary folder ``<tmp>/<prefix><pid>-XXXX`` for this process (FMUs unpacked,
    an SSP's archive), after removing those of the same prefix whose process is gone: a run
    killed with SIGKILL cleans nothing up itself, the next one does.

    Parameters
    ----------
    prefix : str
        The folder's kind (``"fmu-"``, ``"cosim-ssp-"``).
    """
    root = Path(tempfile.gettempdir())
    for folder in root.glob(f"{prefix}*-*"):
        pid = folder.name[len(prefix):].partition("-")[0]
        if pid.isdigit() and folder.is_dir() and not folder.is_symlink() \
                and folder.stat().st_uid == os.getuid() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)
    return tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-")


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's: alive
        return True
    return True
