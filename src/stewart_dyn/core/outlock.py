"""One writer per output folder: an advisory lock held for the whole run.

Every command that writes an output folder (``stewart-dyn reproduce``, ``tune``,
``robustness``, the identification scripts) and the library entry points behind them
(:func:`~stewart_dyn.tuning.runner.run_tuning`, the robustness study, the identification
outputs) hold :func:`output_lock` on the folder: an exclusive :func:`fcntl.flock` on the
file ``DIR/.stewart-dyn.lock``, whose text names the holder (pid, command, host, start
time, UTC). A second process asking for the same folder is refused at once with
:class:`~stewart_dyn.core.exceptions.OutputInUseError` naming the holder (or, with
``wait`` seconds, waits that long for it to finish). Two runs therefore never interleave
their files, and since every file is also written atomically (:mod:`.atomic`) the folder
never holds a half-written one.

The kernel drops the lock when its process ends, however it ends (``SIGKILL`` included),
so no stale lock outlives a crash: the file stays, naming the last holder, and the next
run takes it over, first removing the temporary files a killed writer left
(:func:`~stewart_dyn.core.atomic.sweep_temporaries`; the targets themselves are never
partial). The lock is re-entrant within a process (a command that locks its folder calls
library functions that lock it again); it does not serialize threads of one process.
``flock`` is advisory and local: a folder on a network file system shared by several
hosts is not protected.

>>> import tempfile
>>> with output_lock(tempfile.mkdtemp(), "doctest") as folder:
...     holder(folder).startswith(f"pid {os.getpid()}")
True
"""

from __future__ import annotations

import fcntl
import os
import socket
import threading
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterator

from .atomic import sweep_temporaries
from .exceptions import InputError, OutputInUseError

__all__ = ["LOCK_NAME", "holder", "output_lock"]

#: The lock file in each output folder (hidden; it stays after the run).
LOCK_NAME = ".stewart-dyn.lock"
#: Seconds between two attempts while waiting for another holder.
_POLL_S = 0.1

_held: dict[Path, list[int]] = {}          # folder -> [fd, depth] of the locks this process holds
_guard = threading.Lock()


def holder(folder: str | Path) -> str:
    """The text of ``folder``'s lock file (who holds or last held it); ``""`` if none."""
    try:
        return (Path(folder) / LOCK_NAME).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return ""


@contextmanager
def output_lock(folder: str | Path, command: str, *, wait: float = 0.0) -> Iterator[Path]:
    """Hold the exclusive lock of the output folder ``folder`` (created if needed).

    Parameters
    ----------
    folder : path
        The output folder.
    command : str
        What holds it, written into the lock file for the message another process shows
        (e.g. ``"stewart-dyn tune"``).
    wait : float
        Seconds to wait for another holder to finish before giving up (default 0: refuse
        at once); must be >= 0.

    Yields
    ------
    Path
        The folder, resolved.

    Raises
    ------
    OutputInUseError
        Another process holds the folder (still, after ``wait`` s); names it.
    InputError
        ``wait`` negative or not finite.
    """
    if not 0.0 <= wait < float("inf"):
        raise InputError(f"wait = {wait!r} s: must be finite and >= 0")
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    key = path.resolve()
    with _guard:
        entry = _held.get(key)
        if entry is not None:
            entry[1] += 1
    if entry is not None:
        try:
            yield key
        finally:
            with _guard:
                entry[1] -= 1
        return
    fd = os.open(key / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        _acquire(fd, key, wait)
        _stamp(fd, command)
        sweep_temporaries(key, skip=LOCK_NAME)
        with _guard:
            _held[key] = [fd, 1]
        try:
            yield key
        finally:
            with _guard:
                del _held[key]
    finally:
        os.close(fd)                   # closing the descriptor releases the lock


def _acquire(fd: int, folder: Path, wait: float) -> None:
    """``flock(LOCK_EX)`` on ``fd``, polling for up to ``wait`` s; else :class:`OutputInUseError`."""
    deadline = time.monotonic() + wait
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() >= deadline:
                break
            time.sleep(_POLL_S)
    who = holder(folder) or "another process (it has not yet written its name)"
    waited = f" after waiting {wait:g} s" if wait > 0 else ""
    raise OutputInUseError(f"output folder {folder} is in use by {who}{waited}: two runs into one folder "
                           "would mix their files; wait for it to finish or choose another output folder")


def _stamp(fd: int, command: str) -> None:
    """Write ``pid N: COMMAND on HOST since TIME`` into the (locked) lock file."""
    since = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    text = f"pid {os.getpid()}: {command} on {socket.gethostname()} since {since}\n"
    os.ftruncate(fd, 0)
    os.pwrite(fd, text.encode("utf-8"), 0)
