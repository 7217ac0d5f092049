"""C code generation, compilation and an on-disk cache of CasADi functions.

A function is generated as C, compiled with the system C compiler into a shared library
and loaded back with :func:`casadi.external`. Libraries are cached under
``$STEWART_DYN_CACHE`` (default ``~/.cache/stewart-dyn``), keyed by a hash of the
function's serialization, the compiler flags and the CasADi version: the first call for a
model pays the compile time, later calls (and later processes) load in milliseconds.

Cache safety
------------
* Integrity: each library ``<name>_<key>.so`` has its sha256 beside it
  (``<name>_<key>.so.sha256``, written at build time, ``sha256sum`` format). A library is
  loaded only when its bytes match; a missing, truncated, corrupted or replaced library,
  or a missing or corrupted hash, is rebuilt with a :class:`~stewart_dyn.exceptions.CacheWarning`.
* Concurrency: builds of one key are serialised by ``fcntl.flock`` on ``<name>_<key>.lock``,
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
from typing import Iterator

import casadi as ca

from .atomic import atomic_write_text
from .exceptions import CacheWarning, ConfigurationError, SimulationError

#: -O3 -march=native: 1.4x faster rollouts than -O2 (benchmarks/plant_speed.py); the
#: libraries are built on, and cached for, the machine that runs them (key: CPU model).
CFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fPIC", "-shared", "-fopenmp")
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


def function_key(fn: ca.Function, extra: str = "") -> str:
    """Content hash of a CasADi function (and anything else the library depends on)."""
    h = hashlib.sha256()
    h.update(fn.serialize().encode())
    h.update(" ".join(CFLAGS).encode())
    h.update(ca.__version__.encode())
    h.update(cpu_model().encode())
    h.update(extra.encode())
    return h.hexdigest()[:20]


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


def _build(fn: ca.Function, compiler: str, lib: Path) -> None:
    """Generate C, compile it, and put the library and its sha256 in place atomically."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{fn.name()}.c"
        gen = ca.CodeGenerator(src.name, {"with_header": False})
        gen.add(fn)
        gen.generate(f"{tmp}/")
        out = Path(tmp) / "lib.so"
        proc = subprocess.run([compiler, *CFLAGS, str(src), "-o", str(out), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise SimulationError(f"compiling '{fn.name()}' failed:\n{proc.stderr[-2000:]}")
        digest = file_sha256(out)
        tmp_lib = lib.with_name(f"{lib.name}.{os.getpid()}.tmp")
        try:
            shutil.move(str(out), tmp_lib)
            os.replace(tmp_lib, lib)
        finally:
            tmp_lib.unlink(missing_ok=True)
    atomic_write_text(hash_path(lib), f"{digest}  {lib.name}\n", encoding="ascii")


def compile_function(fn: ca.Function, extra_key: str = "", verbose: bool = False) -> ca.Function:
    """A compiled (C, shared library) equivalent of ``fn``, from the cache when possible.

    A cached library is loaded only if it matches its stored sha256; otherwise it is
    rebuilt (with a :class:`~stewart_dyn.exceptions.CacheWarning` unless this is the
    first build). Builds hold a per-key file lock, so concurrent processes compile once.
    The library is written to a temporary name and renamed into place, so an interrupted
    compile never leaves a half-written file in the cache.
    """
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        raise SimulationError("no C compiler found (set CC or install gcc) to compile "
                              f"'{fn.name()}'")
    folder = cache_dir()
    stem = f"{fn.name()}_{function_key(fn, extra_key)}"
    lib = folder / f"{stem}.so"
    if _defect(lib) is not None:
        with _file_lock(folder / f"{stem}.lock"):
            defect = _defect(lib)        # another process may have built it meanwhile
            if defect is not None:
                if defect != _ABSENT:
                    warnings.warn(f"compile cache: {lib} {defect}; rebuilding it",
                                  CacheWarning, stacklevel=2)
                t0 = time.perf_counter()
                _build(fn, compiler, lib)
                if verbose:
                    print(f"compiled {fn.name()} in {time.perf_counter() - t0:.1f} s -> {lib}")
    return ca.external(fn.name(), str(lib))
