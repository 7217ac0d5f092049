r"""Standalone C code of a controller's step/init functions (CasADi code generation).

:func:`generate_c` writes one self-contained C99 file (plus header) with the functions
``<name>`` (the step) and ``<name>_init``, CasADi's standard calling convention::

    int smcspo(const casadi_real** arg, casadi_real** res, casadi_int* iw,
               casadi_real* w, int mem);          /* arg = {x, y, r, p}, res = {x_next, u, diag} */
    int smcspo_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                    casadi_int* sz_w);             /* work-array sizes */

with ``casadi_real = double`` and ``casadi_int = long long int``. The file needs only the C
standard library (``math.h``), so it can be compiled into a real 100 Hz controller.
:func:`compile_shared` builds a shared library with gcc and :class:`CompiledController`
calls it through :mod:`ctypes`, which is how the tests compare generated C and Python.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.exceptions import SimulationError
from .base import DiscreteController

_REAL = ctypes.c_double
_INT = ctypes.c_longlong


def generate_c(controller: DiscreteController, directory: str | Path) -> Path:
    """Write ``<directory>/<name>.c`` and ``.h`` with the step and init functions; returns
    the path of the C file."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    gen = ca.CodeGenerator(f"{controller.name}.c", {"with_header": True, "casadi_int": "long long int"})
    gen.add(controller.step)
    gen.add(controller.init)
    gen.generate(str(directory) + "/")
    return directory / f"{controller.name}.c"


def find_compiler() -> str | None:
    """Path of ``gcc`` (or ``cc``) if one is installed, else ``None``."""
    return shutil.which("gcc") or shutil.which("cc")


def compile_shared(c_file: str | Path, output: str | Path | None = None,
                   compiler: str | None = None) -> Path:
    """Compile a generated C file into a shared library (``-O2 -std=c99 -Wall -Werror``)."""
    c_file = Path(c_file)
    compiler = compiler or find_compiler()
    if compiler is None:
        raise SimulationError("no C compiler (gcc/cc) found on PATH")
    output = Path(output) if output is not None else c_file.with_suffix(".so")
    cmd = [compiler, "-O2", "-std=c99", "-Wall", "-Werror", "-Wno-unused-variable",
           "-fPIC", "-shared", str(c_file), "-o", str(output), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SimulationError(f"compiling {c_file} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return output


class _CFunction:
    """A CasADi-generated C function of a shared library, callable with numpy arrays."""

    def __init__(self, lib: ctypes.CDLL, fun: ca.Function) -> None:
        self._f = getattr(lib, fun.name())
        self._f.restype = ctypes.c_int
        work = getattr(lib, f"{fun.name()}_work")
        sizes = [_INT() for _ in range(4)]
        if work(*[ctypes.byref(s) for s in sizes]) != 0:
            raise SimulationError(f"{fun.name()}_work failed")
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self._in = [fun.size1_in(i) for i in range(fun.n_in())]
        self._out = [fun.size1_out(i) for i in range(fun.n_out())]
        self._arg = (ctypes.POINTER(_REAL) * max(n_arg, 1))()
        self._res = (ctypes.POINTER(_REAL) * max(n_res, 1))()
        self._iw = (_INT * max(n_iw, 1))()
        self._w = (_REAL * max(n_w, 1))()
        self.name = fun.name()

    def __call__(self, *args: np.ndarray) -> tuple[np.ndarray, ...]:
        ins = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in args]
        for a, n in zip(ins, self._in):
            if a.size != n:
                raise SimulationError(f"{self.name}: input of size {a.size}, expected {n}")
        outs = [np.zeros(n) for n in self._out]
        for i, a in enumerate(ins):
            self._arg[i] = a.ctypes.data_as(ctypes.POINTER(_REAL))
        for i, o in enumerate(outs):
            self._res[i] = o.ctypes.data_as(ctypes.POINTER(_REAL))
        if self._f(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise SimulationError(f"{self.name} returned an error")
        return tuple(outs)


class CompiledController:
    """The generated C of a :class:`DiscreteController`, loaded from a shared library.

    ``step(x, y, r, p) -> (x_next, u, diag)`` and ``init(y0, r0, p) -> (x0,)`` mirror the
    CasADi functions.
    """

    def __init__(self, controller: DiscreteController, library: str | Path) -> None:
        self.controller = controller
        self._lib = ctypes.CDLL(str(Path(library).resolve()))
        self.step = _CFunction(self._lib, controller.step)
        self.init = _CFunction(self._lib, controller.init)

    @classmethod
    def build(cls, controller: DiscreteController, directory: str | Path) -> "CompiledController":
        """Generate, compile and load ``controller`` in ``directory``."""
        c_file = generate_c(controller, directory)
        return cls(controller, compile_shared(c_file))
