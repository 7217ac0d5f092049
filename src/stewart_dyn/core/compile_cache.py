"""The on-disk cache of compiled C libraries: a private folder, sha256-checked loads, locked builds.

Libraries are cached under ``$STEWART_DYN_CACHE`` (default ``~/.cache/stewart-dyn``) by a
name that carries a content key chosen by the caller (:func:`stewart_dyn.sim.compiled.library_stem`
for CasADi functions, :func:`stewart_dyn.model.fk_native.library_path` for the compiled
forward kinematics); the key includes the CPU model (:func:`cpu_model`) so that a cache
moved to another machine recompiles.

Cache safety
------------
* Integrity: each library ``<stem>.so`` has its sha256 beside it
  (``<stem>.so.sha256``, written at build time, ``sha256sum`` format). A library is
  loaded only when its bytes match; a missing, truncated, corrupted or replaced library,
  or a missing or corrupted hash, is rebuilt with a :class:`~stewart_dyn.core.exceptions.CacheWarning`.
* Concurrency: builds of one key are serialised by ``fcntl.flock`` on ``<stem>.lock``,
  so processes starting together compile once and the others load that library.
* Permissions: the folder is created user-only (0o700); a folder that other users can
  write (or own) is refused, since a library planted there would be run.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import shutil
import stat
import subprocess
import tempfile
import time
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence

from .atomic import atomic_write_text
from .exceptions import CacheWarning, ConfigurationError, SimulationError

#: Suffix of the file holding a library's sha256 (appended to the library's name).
HASH_SUFFIX = ".sha256"
_ABSENT = "absent"      # neither library nor hash: a first build, no warning


def cpu_model() -> str:
    """The CPU model name, so that a cache moved to another machine recompiles."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cache_dir() -> Path:
    """The directory of compiled libraries (created on demand, user-only: mode 0o700).

    Raises
    ------
    ConfigurationError
        The path (``$STEWART_DYN_CACHE``) exists but is not a directory, cannot be
        created, or is writable by other users or owned by another user.
    """
    path = Path(os.environ.get("STEWART_DYN_CACHE", Path.home() / ".cache" / "stewart-dyn"))
    where = f"compile cache '{path}' (set STEWART_DYN_CACHE to use another folder)"
    if path.exists() and not path.is_dir():
        raise ConfigurationError(f"{where} exists and is not a directory")
    created = not path.exists()
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        if created:
            os.chmod(path, 0o700)
    except OSError as exc:
        raise ConfigurationError(f"cannot create {where}: {exc.strerror or exc}") from None
    _check_private(path, where)
    return path


def _check_private(path: Path, where: str) -> None:
    """Refuse a cache folder that another user could plant a library in."""
    st = path.stat()
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) or st.st_uid != os.getuid():
        raise ConfigurationError(
            f"{where} is writable by other users or not owned by you (mode "
            f"{stat.S_IMODE(st.st_mode):#o}, owner uid {st.st_uid}): a library planted there "
            f"would be loaded; run 'chmod 700 {path}' or choose another folder")


def file_sha256(path: Path) -> str:
    """Hex sha256 of the bytes of ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def hash_path(lib: Path) -> Path:
    """The file holding the sha256 of library ``lib``."""
    return lib.with_name(lib.name + HASH_SUFFIX)


def _stored_hash(lib: Path) -> str | None:
    """The sha256 stored for ``lib``, ``None`` if the file is unreadable or malformed."""
    try:
        token = hash_path(lib).read_text(encoding="ascii").split(maxsplit=1)[0]
    except (OSError, UnicodeDecodeError, IndexError):
        return None
    ok = len(token) == 64 and all(c in "0123456789abcdef" for c in token)
    return token if ok else None


def _defect(lib: Path) -> str | None:
    """Why ``lib`` must not be loaded; ``None`` if it matches its stored sha256."""
    has_lib, has_hash = lib.is_file(), hash_path(lib).is_file()
    if not (has_lib or has_hash):
        return _ABSENT
    if not has_lib:
        return "is missing (its sha256 file is there)"
    if not has_hash:
        return f"has no {HASH_SUFFIX} file"
    stored = _stored_hash(lib)
    if stored is None:
        return f"has a corrupted {HASH_SUFFIX} file"
    actual = file_sha256(lib)
    if actual != stored:
        return (f"does not match its stored sha256 ({actual[:12]}... != {stored[:12]}...): "
                "truncated, corrupted or replaced")
    return None


@contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``path`` (created user-only) for the block."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)          # releases the lock



def c_compiler(what: str) -> str:
    """Path of the C compiler (``$CC``, else ``gcc``, else ``cc``) to build ``what``.

    Raises
    ------
    SimulationError
        No compiler is installed.
    """
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        raise SimulationError(f"no C compiler found (set CC or install gcc) to compile '{what}'")
    return compiler


def run_compiler(cmd: Sequence[str], what: str) -> None:
    """Run a compiler command line; SimulationError with its stderr if it fails."""
    proc = subprocess.run(list(cmd), capture_output=True, text=True)
    if proc.returncode != 0:
        raise SimulationError(f"compiling '{what}' failed:\n{proc.stderr[-2000:]}")


def _install(out: Path, lib: Path) -> None:
    """Move the freshly built ``out`` to ``lib`` atomically, then write its sha256."""
    digest = file_sha256(out)
    tmp_lib = lib.with_name(f"{lib.name}.{os.getpid()}.tmp")
    try:
        shutil.move(str(out), tmp_lib)
        os.replace(tmp_lib, lib)
    finally:
        tmp_lib.unlink(missing_ok=True)
    atomic_write_text(hash_path(lib), f"{digest}  {lib.name}\n", encoding="ascii")


def cached_library(stem: str, build: Callable[[Path, Path], None], *, verbose: bool = False) -> Path:
    """The path of the cached library ``<cache>/<stem>.so``, built first if needed.

    ``build(tmp, out)`` must write the library to ``out`` (scratch files go to the
    temporary folder ``tmp``). A cached library is used only if it matches its stored
    sha256; otherwise it is rebuilt (with a :class:`~stewart_dyn.core.exceptions.CacheWarning`
    unless this is the first build). Builds hold a per-stem file lock, so concurrent
    processes compile once; the library is renamed into place, so an interrupted compile
    never leaves a half-written file in the cache.
    """
    folder = cache_dir()
    lib = folder / f"{stem}.so"
    if _defect(lib) is not None:
        with _file_lock(folder / f"{stem}.lock"):
            defect = _defect(lib)        # another process may have built it meanwhile
            if defect is not None:
                if defect != _ABSENT:
                    warnings.warn(f"compile cache: {lib} {defect}; rebuilding it",
                                  CacheWarning, stacklevel=4)
                t0 = time.perf_counter()
                with tempfile.TemporaryDirectory() as tmp:
                    out = Path(tmp) / "lib.so"
                    build(Path(tmp), out)
                    _install(out, lib)
                if verbose:
                    print(f"compiled {stem} in {time.perf_counter() - t0:.1f} s -> {lib}")
    return lib
