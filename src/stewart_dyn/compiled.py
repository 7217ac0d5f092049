"""C code generation, compilation and an on-disk cache of CasADi functions.

A function is generated as C, compiled with the system C compiler into a shared library
and loaded back with :func:`casadi.external`. Libraries are cached under
``$STEWART_DYN_CACHE`` (default ``~/.cache/stewart-dyn``), keyed by a hash of the
function's serialization, the compiler flags and the CasADi version: the first call for a
model pays the compile time, later calls (and later processes) load in milliseconds.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca

from .exceptions import SimulationError

#: -O3 -march=native: 1.4x faster rollouts than -O2 (benchmarks/plant_speed.py); the
#: libraries are built on, and cached for, the machine that runs them (key: CPU model).
CFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fPIC", "-shared", "-fopenmp")


def _cpu_model() -> str:
    """The CPU model name, so that a cache moved to another machine recompiles."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cache_dir() -> Path:
    """The directory of compiled libraries (created on demand)."""
    path = Path(os.environ.get("STEWART_DYN_CACHE", Path.home() / ".cache" / "stewart-dyn"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def function_key(fn: ca.Function, extra: str = "") -> str:
    """Content hash of a CasADi function (and anything else the library depends on)."""
    h = hashlib.sha256()
    h.update(fn.serialize().encode())
    h.update(" ".join(CFLAGS).encode())
    h.update(ca.__version__.encode())
    h.update(_cpu_model().encode())
    h.update(extra.encode())
    return h.hexdigest()[:20]


def compile_function(fn: ca.Function, extra_key: str = "", verbose: bool = False) -> ca.Function:
    """A compiled (C, shared library) equivalent of ``fn``, from the cache when possible.

    The library is written to a temporary name and renamed into place, so an interrupted
    compile never leaves a half-written file in the cache.
    """
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        raise SimulationError("no C compiler found (set CC or install gcc) to compile "
                              f"'{fn.name()}'")
    key = function_key(fn, extra_key)
    lib = cache_dir() / f"{fn.name()}_{key}.so"
    if not lib.exists():
        t0 = time.perf_counter()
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
            tmp_lib = lib.with_suffix(f".{os.getpid()}.tmp")
            shutil.move(str(out), tmp_lib)
            os.replace(tmp_lib, lib)
        if verbose:
            print(f"compiled {fn.name()} in {time.perf_counter() - t0:.1f} s -> {lib}")
    return ca.external(fn.name(), str(lib))
