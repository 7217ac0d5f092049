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
  or a missing or corrupted hash, is rebuilt with a :class:`~stewart_dyn.core.exceptions.CacheWarning`.
* Concurrency: builds of one key are serialised by ``fcntl.flock`` on ``<name>_<key>.lock``,
  so processes starting together compile once and the others load that library.
* Permissions: the folder is created user-only (0o700); a folder that other users can
  write (or own) is refused, since a library planted there would be run.
"""

from __future__ import annotations

import ctypes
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
import numpy as np

from ..core.atomic import atomic_write_text
from ..core.exceptions import CacheWarning, ConfigurationError, SimulationError
from .lanemath import SCALAR_MATH, scalar_source
from .simd import VERSION as SIMD_VERSION, lane_source

#: -O3 -march=native: 1.4x faster rollouts than -O2 (benchmarks/plant_speed.py); the
#: libraries are built on, and cached for, the machine that runs them (key: CPU model).
#: -fno-semantic-interposition lets the compiler inline CasADi's helpers (casadi_sq,
#: casadi_fmax, ...), which a shared library otherwise calls through the PLT.
#: -ffp-contract=off: no fused multiply-adds, so that the scalar and the SIMD library
#: (:mod:`stewart_dyn.sim.simd`) round every operation alike and a trajectory's result is
#: bitwise the same in any batch, lane or thread.
CFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-semantic-interposition",
          "-ffp-contract=off", "-fPIC", "-shared", "-fopenmp")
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
    h.update(str(getattr(ca, "__version__", "unknown")).encode())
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


def _build(fn: ca.Function, compiler: str, lib: Path, lanes: int = 1) -> None:
    """Generate C, compile it (as the C++ of :func:`stewart_dyn.sim.simd.lane_source` for
    ``lanes`` > 1), and put the library and its sha256 in place atomically."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{fn.name()}.c"
        gen = ca.CodeGenerator(src.name, {"with_header": False})
        gen.add(fn)
        gen.generate(f"{tmp}/")
        lang = []
        if lanes == 1:
            src.write_text(scalar_source(src.read_text()))
        else:
            src = src.with_suffix(".cpp")
            src.write_text(lane_source(src.with_suffix(".c").read_text(), lanes))
            compiler, lang = shutil.which(os.environ.get("CXX", "g++")) or compiler, ["-x", "c++"]
        out = Path(tmp) / "lib.so"
        proc = subprocess.run([compiler, *CFLAGS, *lang, str(src), "-o", str(out), "-lm"],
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


def library_stem(fn: ca.Function, extra_key: str = "", lanes: int = 1) -> str:
    """The cache name (without suffix) of ``fn``'s library: its name, ``x{lanes}`` for a
    SIMD build, and the key of the function, the flags and the math prelude of the build
    (:mod:`stewart_dyn.sim.lanemath`, :mod:`stewart_dyn.sim.simd`)."""
    build = (f"|lanes {lanes}|simd {SIMD_VERSION}|{lane_source('', lanes)}" if lanes > 1
             else f"|scalar math|{SCALAR_MATH}")
    key = function_key(fn, extra_key + build)
    return f"{fn.name()}_{key}" if lanes == 1 else f"{fn.name()}_x{lanes}_{key}"


def compiled_library(fn: ca.Function, extra_key: str = "", verbose: bool = False,
                     lanes: int = 1) -> Path:
    """The path of a shared library of ``fn``, built or taken from the cache; ``lanes`` > 1:
    the SIMD library computing that many evaluations per call (:mod:`stewart_dyn.sim.simd`).

    A cached library is used only if it matches its stored sha256; otherwise it is
    rebuilt (with a :class:`~stewart_dyn.core.exceptions.CacheWarning` unless this is the
    first build). Builds hold a per-key file lock, so concurrent processes compile once.
    The library is written to a temporary name and renamed into place, so an interrupted
    compile never leaves a half-written file in the cache.
    """
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        raise SimulationError("no C compiler found (set CC or install gcc) to compile "
                              f"'{fn.name()}'")
    folder = cache_dir()
    stem = library_stem(fn, extra_key, lanes)
    lib = folder / f"{stem}.so"
    if _defect(lib) is not None:
        with _file_lock(folder / f"{stem}.lock"):
            defect = _defect(lib)        # another process may have built it meanwhile
            if defect is not None:
                if defect != _ABSENT:
                    warnings.warn(f"compile cache: {lib} {defect}; rebuilding it",
                                  CacheWarning, stacklevel=3)
                t0 = time.perf_counter()
                _build(fn, compiler, lib, lanes)
                if verbose:
                    print(f"compiled {fn.name()} in {time.perf_counter() - t0:.1f} s -> {lib}")
    return lib


def compile_function(fn: ca.Function, extra_key: str = "", verbose: bool = False) -> ca.Function:
    """A compiled (C, shared library) equivalent of ``fn``, from the cache when possible
    (:func:`compiled_library`), loaded as a CasADi function."""
    return ca.external(fn.name(), str(compiled_library(fn, extra_key, verbose)))


def compile_native(fn: ca.Function, extra_key: str = "", verbose: bool = False,
                   lanes: int = 1) -> "NativeFunction":
    """Like :func:`compile_function`, but called directly on numpy buffers
    (:class:`NativeFunction`: no conversion to CasADi matrices, the GIL released), with
    ``lanes`` evaluations per call (SIMD, :mod:`stewart_dyn.sim.simd`) if > 1."""
    return NativeFunction(fn, compiled_library(fn, extra_key, verbose, lanes), lanes)


class NativeFunction:
    """A compiled CasADi function called through ``ctypes`` on numpy buffers.

    The generated C entry point ``int name(const double** arg, double** res,
    casadi_int* iw, double* w, int mem)`` is called with pointers to the callers'
    float64 C-contiguous arrays, so inputs and outputs are never copied: a dense
    ``(rows, cols)`` CasADi matrix is column-major, i.e. the numpy array of shape
    ``(cols, rows)``. ``ctypes`` releases the GIL during the call, so threads holding their
    own :meth:`workspace` run calls in parallel. Inputs and outputs must be dense. With
    ``lanes`` > 1 every entry is ``lanes`` consecutive doubles, one per evaluation: the
    array of shape ``(cols, rows, lanes)``.
    """

    def __init__(self, fn: ca.Function, lib: Path, lanes: int = 1) -> None:
        name = fn.name()
        self.name, self.path, self.lanes = name, lib, lanes
        self._dll = ctypes.CDLL(str(lib))
        for kind, size in (("int", 8), ("real", 8 * lanes)):
            got = getattr(self._dll, f"{name}_casadi_{kind}_size")()
            if got != size:
                raise SimulationError(f"'{lib}': casadi_{kind} has {got} bytes, expected {size}")
        sparsity = [fn.sparsity_in(i) for i in range(fn.n_in())] + \
                   [fn.sparsity_out(i) for i in range(fn.n_out())]
        if not all(sp.is_dense() for sp in sparsity):
            raise SimulationError(f"'{name}': NativeFunction needs dense inputs and outputs")
        self.n_in = fn.n_in()
        self.sizes = [sp.nnz() * lanes for sp in sparsity]
        sz = [ctypes.c_longlong() for _ in range(4)]
        getattr(self._dll, f"{name}_work")(*(ctypes.byref(v) for v in sz))
        self._sz_arg, self._sz_res, self._sz_iw, self._sz_w = (int(v.value) for v in sz)
        self._eval = getattr(self._dll, name)
        self._eval.restype = ctypes.c_int
        self._eval.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        getattr(self._dll, f"{name}_incref")()

    def workspace(self) -> tuple:
        """Argument and result pointer arrays and the work vectors of one caller (thread)."""
        return ((ctypes.c_void_p * max(self._sz_arg, 1))(), (ctypes.c_void_p * max(self._sz_res, 1))(),
                np.zeros(max(self._sz_iw, 1), dtype=np.int64), np.zeros(max(self._sz_w, 1) * self.lanes))

    def __call__(self, arrays: list[np.ndarray], workspace: tuple | None = None) -> None:
        """Evaluate: ``arrays`` are the inputs then the outputs (written in place), each a
        float64 C-contiguous array of the input's or output's number of entries."""
        arg, res, iw, w = workspace if workspace is not None else self.workspace()
        for k, (a, n) in enumerate(zip(arrays, self.sizes)):
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != n:
                raise SimulationError(f"'{self.name}' argument {k}: need {n} contiguous float64 "
                                      f"entries, got {a.size} {a.dtype}")
            (arg if k < self.n_in else res)[k if k < self.n_in else k - self.n_in] = a.ctypes.data
        if self._eval(arg, res, iw.ctypes.data, w.ctypes.data, 0):
            raise SimulationError(f"evaluating '{self.name}' failed")
