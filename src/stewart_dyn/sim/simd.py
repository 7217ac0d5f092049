r"""SIMD across trajectories: CasADi's generated C, recompiled with W trajectories per scalar.

CasADi generates scalar C in which every value is a ``casadi_real`` (``#define``-able,
``double`` by default). :func:`lane_source` compiles the same text as C++ with
``casadi_real`` defined as :class:`V` below, a vector of ``W`` doubles (GCC vector
extension: AVX2 for W = 4, AVX-512 for W = 8) with the arithmetic, comparison and logical
operators and the math functions applied lane by lane. Every instruction of the generated
code then computes W independent trajectories at once; nothing in the generated code is
special-cased, so any function CasADi generates works, as long as it

* uses ``casadi_real`` values only arithmetically (never as a branch condition or an
  index): CasADi's element-wise code does; the conditionals ``(c?a:b)`` that it prints
  for ``if_else`` are rewritten to a lane-wise select, :func:`rewrite_ternaries`;
* calls only the math functions of :data:`PRELUDE`.

Anything else does not compile, and the caller falls back to scalar code
(:func:`stewart_dyn.sim.compiled.compile_native`). Memory layout: an entry of an input,
output or work vector is W consecutive doubles (entry-major, lane-minor), i.e. the
numpy array of shape ``(..., entries, W)``. Each lane computes exactly the scalar
operations of the scalar code (IEEE double, the same order; ``fmin``, ``fmax``, ``exp``,
``expm1`` and ``tanh`` the whole-vector code of :mod:`stewart_dyn.sim.lanemath`, which the scalar
library uses too, the other functions lane by lane from the same libm), and both libraries are
built without fused multiply-adds (:data:`stewart_dyn.sim.compiled.CFLAGS`), so a lane
reproduces the scalar library's result bit for bit (``tests/test_simd.py``).

Measured (``benchmarks/plant_speed.py``, AVX2, W = 4, 2 threads): 1.6-1.8x faster per
trajectory than the scalar library on the simulation plant, 1.7-1.9x on the experiment
plant (tanh, exp and the trigonometry of the kinematics stay scalar calls per lane).

Number formats (:data:`PRECISIONS`, ``ClosedLoop(..., precision=)``): "float64" (the
default, above); "float32": ``casadi_real`` a vector of W floats (8 per AVX2 register, 16
with AVX-512), the buffers float32 arrays (:attr:`~stewart_dyn.sim.compiled.NativeFunction.dtype`),
``exp``/``expm1``/``tanh`` the float versions of :mod:`stewart_dyn.sim.lanemath` (within
1.2, 1.6 and 2.5 ulp of float32), the other functions libm's float versions lane by lane;
every operation rounds to float32 (unit roundoff :math:`2^{-24}`), the states too, so a
state accumulates one float32 rounding per step (a 1 m leg: 6e-8 m; a 1e7 Pa chamber:
0.5 Pa). "mixed" (:mod:`stewart_dyn.sim.mixed`): float64 lanes with the plant's
right-hand side in float32. Neither is bitwise the float64 result; how far they are
(the 5 um step guard) is measured in ``benchmarks/plant_speed.py``.
"""

from __future__ import annotations

import re
from string import Template

from ..core.exceptions import InputError
from . import lanemath

#: Version of the transformation (part of the compile-cache key with the prelude's text).
VERSION = 3
#: Number formats of the SIMD lanes and the bytes of a ``casadi_real`` (the numpy buffers):
#: "mixed" is float64 but the plant's right-hand side in float32 (:mod:`stewart_dyn.sim.mixed`).
PRECISIONS = {"float64": 8, "float32": 4, "mixed": 8}
#: Lanes per vector by instruction set and number format (numbers per register; mixed: the
#: float32 right-hand side's width).
LANES_BY_PRECISION = {"float64": {"avx512f": 8, "avx2": 4}, "float32": {"avx512f": 16, "avx2": 8},
                      "mixed": {"avx512f": 16, "avx2": 8}}
#: Lanes per vector by instruction set (doubles per register).
LANES = LANES_BY_PRECISION["float64"]

#: Math functions of C's <math.h> that the prelude provides lane by lane.
MATH_1 = ("sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "exp", "log", "tanh", "sinh",
          "cosh", "floor", "ceil", "erf", "log1p", "expm1", "cbrt", "round", "trunc")
MATH_2 = ("pow", "atan2", "fmod", "copysign", "hypot")

PRELUDE = Template(r"""
#include <math.h>
typedef $real casadi_vec __attribute__((vector_size($bytes * LANES), aligned($bytes)));
typedef $int casadi_mask __attribute__((vector_size($bytes * LANES), aligned($bytes)));
struct V {
  casadi_vec v;
  V() = default;
  V(double x) { v = casadi_vec{} + ${cast}x; }
};
static inline V mk(casadi_vec x) { V r; r.v = x; return r; }
static inline V msk(casadi_mask m) { return mk(m ? casadi_vec{} + 1.0$f : casadi_vec{}); }
static inline V operator+(V a, V b) { return mk(a.v + b.v); }
static inline V operator-(V a, V b) { return mk(a.v - b.v); }
static inline V operator*(V a, V b) { return mk(a.v * b.v); }
static inline V operator/(V a, V b) { return mk(a.v / b.v); }
static inline V operator-(V a) { return mk(-a.v); }
static inline V operator+(V a) { return a; }
static inline V& operator+=(V& a, V b) { a.v += b.v; return a; }
static inline V& operator-=(V& a, V b) { a.v -= b.v; return a; }
static inline V& operator*=(V& a, V b) { a.v *= b.v; return a; }
static inline V& operator/=(V& a, V b) { a.v /= b.v; return a; }
static inline V operator<(V a, V b) { return msk(a.v < b.v); }
static inline V operator<=(V a, V b) { return msk(a.v <= b.v); }
static inline V operator>(V a, V b) { return msk(a.v > b.v); }
static inline V operator>=(V a, V b) { return msk(a.v >= b.v); }
static inline V operator==(V a, V b) { return msk(a.v == b.v); }
static inline V operator!=(V a, V b) { return msk(a.v != b.v); }
static inline V operator!(V a) { return msk(a.v == 0.0$f); }
static inline V operator&&(V a, V b) { return msk((a.v != 0.0$f) & (b.v != 0.0$f)); }
static inline V operator||(V a, V b) { return msk((a.v != 0.0$f) | (b.v != 0.0$f)); }
/* (c ? a : b) of the generated code: lane-wise for a V condition, plain C otherwise */
static inline V casadi_sel(V c, V a, V b) { return mk(c.v != 0.0$f ? a.v : b.v); }
template <class C, class A, class B>
static inline auto casadi_sel(const C& c, const A& a, const B& b) -> decltype(c ? a : b) {
  return c ? a : b;
}
/* fabs: a whole-vector operation (fmax, fmin, exp, expm1, tanh: stewart_dyn.sim.lanemath) */
static inline V fabs(V a) { return mk((casadi_vec)((casadi_mask)a.v & (casadi_mask{} + $abs_mask))); }
#define LANEWISE1(f) static inline V f(V a) { V r; \
  for (int l = 0; l < LANES; ++l) r.v[l] = ::f(a.v[l]); return r; }
#define LANEWISE2(f) static inline V f(V a, V b) { V r; \
  for (int l = 0; l < LANES; ++l) r.v[l] = ::f(a.v[l], b.v[l]); return r; }
""")

#: What :data:`PRELUDE` is filled with per number format.
PRELUDE_FORMATS = {
    "float64": dict(real="double", int="long long", bytes=8, cast="", f="", abs_mask="0x7fffffffffffffffLL"),
    "float32": dict(real="float", int="int", bytes=4, cast="(float)", f="f", abs_mask="0x7fffffff"),
}

_TERNARY_FREE = re.compile(r"#if __STDC_VERSION__ < 199901L")


def _enclosing_ternary(line: str, q: int) -> tuple[int, int, int] | None:
    """(open paren, ':' , close paren) positions of the parenthesised ternary whose '?'
    is at ``q``, or None if it is not directly enclosed in parentheses."""
    depth, start = 0, None
    for i in range(q - 1, -1, -1):
        ch = line[i]
        if ch == ")":
            depth += 1
        elif ch == "(":
            if depth == 0:
                start = i
                break
            depth -= 1
        elif ch in ";,=" and depth == 0:
            return None
    if start is None:
        return None
    depth, colon = 0, None
    for i in range(q + 1, len(line)):
        ch = line[i]
        if ch in "([":
            depth += 1
        elif ch in ")]":
            if depth == 0:
                return (start, colon, i) if colon is not None else None
            depth -= 1
        elif ch in "?,;" and depth == 0:
            return None                        # nested, or one argument of a call
        elif ch == ":" and depth == 0:
            colon = i
    return None


def rewrite_ternaries(code: str) -> str:
    """Every ``(c?a:b)`` that fills a pair of parentheses becomes ``(casadi_sel(c,a,b))``;
    other conditionals (``p ? a : b`` on pointers, a call's argument) are left alone."""
    out = []
    for line in code.splitlines():
        while True:
            found = [_enclosing_ternary(line, q) for q, ch in enumerate(line) if ch == "?"]
            spans = [s for s in found if s is not None]
            if not spans:
                break
            a, c, b = spans[0]
            q = line.index("?", a)
            line = (f"{line[:a + 1]}casadi_sel({line[a + 1:q]},{line[q + 1:c]},{line[c + 1:b]})"
                    f"{line[b:]}")
        out.append(line)
    return "\n".join(out) + "\n"


def lane_source(code: str, lanes: int, precision: str = "float64") -> str:
    """The C++ text computing ``lanes`` trajectories per scalar of the generated ``code``,
    every ``casadi_real`` a ``precision`` number ("float64", "float32"; "mixed":
    :func:`stewart_dyn.sim.mixed.mixed_source`)."""
    check_lanes(lanes, precision)
    if precision == "mixed":
        raise ValueError("lane_source builds float64 and float32 lanes; mixed: stewart_dyn.sim.mixed.mixed_source")
    return assemble(code, lanes, precision)


def check_lanes(lanes: int, precision: str) -> None:
    """ValueError unless ``lanes`` is a vector width of ``precision`` (:data:`LANES_BY_PRECISION`)."""
    check_precision(precision, "precision")
    allowed = sorted(LANES_BY_PRECISION[precision].values())
    if lanes not in allowed:
        raise ValueError(f"lanes must be one of {allowed} for {precision}, got {lanes}")


def assemble(code: str, lanes: int, precision: str, extra: str = "") -> str:
    """The prelude of ``precision``, its math, ``extra`` C++ and the rewritten ``code``."""
    maths = "\n".join([f"LANEWISE1({f})" for f in MATH_1 if f not in lanemath.FUNCTIONS]
                      + [f"LANEWISE2({f})" for f in MATH_2] + [lanemath.vector_math(precision)])
    # C99's fmin/fmax/fabs paths of CasADi's helpers (C++ leaves __STDC_VERSION__ undefined)
    body = rewrite_ternaries(_TERNARY_FREE.sub("#if 0", code))
    prelude = PRELUDE.substitute(PRELUDE_FORMATS[precision])
    return (f"#define LANES {lanes}\n{prelude}\n{maths}\n{extra}#define casadi_real V\n{body}")


def check_precision(value: object, name: str) -> str:
    """``value`` if it is one of :data:`PRECISIONS`, else an InputError naming ``name``."""
    if not isinstance(value, str) or value not in PRECISIONS:
        raise InputError(f"{name} must be one of {list(PRECISIONS)} (the SIMD lanes' number "
                         f"format), got {value!r}")
    return value


def native_lanes(precision: str = "float64") -> int:
    """Numbers of ``precision`` per vector register of this CPU (from /proc/cpuinfo
    flags), 1 if unknown."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            flags = next((line.split(":", 1)[1].split() for line in fh if line.startswith("flags")), [])
    except OSError:
        return 1
    return next((n for flag, n in LANES_BY_PRECISION[precision].items() if flag in flags), 1)


def default_lanes(precision: str = "float64") -> int:
    """SIMD lanes of rollouts: one AVX2 register (256 bits: 4 doubles, 8 floats) where the
    CPU has AVX2 or wider, else 1 (float64) or 8 (float32: the lanes need a vector type)."""
    avx2 = LANES_BY_PRECISION[precision]["avx2"]
    return avx2 if native_lanes(precision) >= avx2 or precision != "float64" else 1


def wide_lanes(precision: str = "float64") -> int | None:
    """The CPU's widest float64 lanes where they are wider than :func:`default_lanes` (8 with
    AVX-512), for the large batches of a loop at the default width
    (:func:`stewart_dyn.sim.batch.lane_plan`); ``None`` otherwise and for float32 and mixed."""
    widest = native_lanes(precision)
    return widest if precision == "float64" and widest > default_lanes(precision) else None
