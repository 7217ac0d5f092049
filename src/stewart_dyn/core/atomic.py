"""Atomic output files: write a temporary file in the target folder, then rename it.

A process killed while writing leaves the previous file (or none), never a partial one:
the data go to a hidden temporary file beside the target, are flushed to disk, and
:func:`os.replace` (atomic on POSIX within one file system) puts them in place. On any
error the temporary file is removed and the target is left untouched; an :class:`OSError`
(e.g. ``ENOSPC``, a full disk) is raised naming the target file.

>>> from pathlib import Path; import tempfile
>>> p = atomic_write_text(Path(tempfile.mkdtemp()) / "a.txt", "hello")
>>> p.read_text()
'hello'
"""

from __future__ import annotations

import os
import re
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Iterator

from .exceptions import InputError

__all__ = ["atomic_open", "atomic_savefig", "atomic_write_bytes", "atomic_write_text", "save_png_svg",
           "sweep_temporaries", "writable_folder"]

#: The names of :func:`atomic_open`'s temporary files: ``.<target>.<8 random characters>.tmp``
#: (the alphabet of :func:`tempfile.mkstemp`).
TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process umask, read once at import (reading it means setting it, not thread-safe).
_UMASK = _read_umask()


@contextmanager
def atomic_open(path: str | Path, mode: int = 0o644) -> Iterator[IO[bytes]]:
    """A binary file handle whose contents replace ``path`` when the block exits cleanly.

    Parameters
    ----------
    path : path
        The target file; its folder must exist.
    mode : int
        Permission bits of the new file (before the umask is applied).

    Yields
    ------
    file object
        Open for binary writing on a temporary file in the folder of ``path``.
    """
    path = Path(path)
    with _naming(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with _naming(path), os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        with _naming(path):
            os.chmod(tmp, mode & ~_UMASK)
            os.replace(tmp, path)
    except BaseException:
        with _ignored_missing():
            os.unlink(tmp)
        raise


@contextmanager
def _naming(path: Path) -> Iterator[None]:
    """Re-raise an :class:`OSError` (a full disk: ``ENOSPC``, a quota, a read-only folder)
    with the target ``path`` as its file name, so that the message names the output file
    rather than the temporary one or none (a failed ``write`` carries no file name)."""
    try:
        yield
    except OSError as exc:
        if exc.filename == str(path) or exc.errno is None:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc


def sweep_temporaries(folder: str | Path, skip: str | None = None) -> list[Path]:
    """Remove the temporary files a killed writer (``SIGKILL``, power loss) left in ``folder``
    and its sub-folders, except in sub-folders holding a file named ``skip`` (other output
    folders, each swept by its own run); returns the removed paths.

    Only for a folder no other process writes to (its lock is held,
    :mod:`stewart_dyn.core.outlock`): a live writer's temporary file would be removed too.
    """
    removed = []
    for root, dirs, files in os.walk(folder):
        if skip is not None and root != str(folder) and skip in files:
            dirs.clear()
            continue
        for name in files:
            if TEMPORARY.match(name):
                with _ignored_missing():
                    os.unlink(os.path.join(root, name))
                    removed.append(Path(root, name))
    return removed


@contextmanager
def _ignored_missing() -> Iterator[None]:
    try:
        yield
    except FileNotFoundError:
        pass


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path) as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (``encoding``, default UTF-8); returns the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_savefig(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig(path, **kwargs)`` atomically; returns the path.

    The format is taken from ``kwargs["format"]`` or else from the suffix of ``path``
    (matplotlib cannot infer it from the temporary file's name).
    """
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".").lower() or None)
    with atomic_open(path) as fh:
        fig.savefig(fh, **kwargs)
    return path


def save_png_svg(fig: Any, out_dir: str | Path, name: str, dpi: int = 110) -> Path:
    """Lay out ``fig`` and write ``out_dir/name.png`` and ``.svg`` atomically (the folder made
    if needed); returns the PNG path. The caller closes the figure."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    png = atomic_savefig(fig, out_dir / f"{name}.png", dpi=dpi)
    atomic_savefig(fig, out_dir / f"{name}.svg", dpi=dpi)
    return png



def writable_folder(path: str | Path, what: str = "--out") -> Path:
    """``path`` as an existing folder this process can write, checked before any work.

    The nearest existing ancestor must be a folder this process may write in (checked before
    anything is created); then the folder (and its parents) is created and a probe file written
    and removed in it, so that a read-only or unreachable output folder
    (``--out /proc/forbidden``) fails at once, not after minutes of computation.

    Raises
    ------
    InputError
        The folder cannot be created or written; the message names ``what`` and the path.
    """
    folder = Path(path)
    probe = folder.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{what} {path}: {probe} exists and is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{what} {path}: cannot write in {probe} (permission denied); choose a writable folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{what} {str(path)!r}: not a writable folder ({exc.strerror or exc})") from None
    return folder
