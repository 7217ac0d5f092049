"""The generated code's exp, expm1, tanh, fmin and fmax (stewart_dyn.sim.lanemath) against
numpy's (glibc's) functions, through a compiled CasADi function: scalar library within a
few ulp, the SIMD library equal to it bit for bit, C99's NaN rule, overflow and underflow."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.sim.compiled import compile_native
from stewart_dyn.sim.lanemath import SCALAR_MATH, scalar_source
from stewart_dyn.sim.simd import native_lanes

#: Measured maximum error (ulp of glibc's value) of each function.
ULP = {"exp": 1.0, "expm1": 2.0, "tanh": 3.0}


def arguments() -> np.ndarray:
    rng = np.random.default_rng(0)
    sign = rng.choice([-1.0, 1.0], 4000)
    return np.concatenate([rng.uniform(-750.0, 712.0, 4000), rng.uniform(-40.0, 40.0, 4000),
                           rng.uniform(-1.0, 1.0, 4000), rng.normal(0.0, 1e-3, 4000),
                           sign * 10.0 ** rng.uniform(-300.0, 0.0, 4000),
                           [0.0, -0.0, 709.78, 709.79, -708.5, -745.1, -746.0, 0.7, -0.7, 0.35, -0.35]])


@pytest.fixture(scope="module")
def functions():
    x = ca.SX.sym("x")
    fn = ca.Function("lanemath_probe", [x], [ca.vertcat(ca.exp(x), ca.expm1(x), ca.tanh(x),
                                                        ca.fmax(x, 0.5), ca.fmin(x, 0.5))])
    return fn, compile_native(fn.map(1))


def evaluate(native, xs: np.ndarray) -> np.ndarray:
    out = np.zeros(5)
    rows = []
    work = native.workspace()
    for v in xs:
        native([np.array([v]), out], work)
        rows.append(out.copy())
    return np.array(rows)


def ulp_error(ours: np.ndarray, ref: np.ndarray) -> float:
    regular = np.isfinite(ref) & (ref != 0.0)
    assert np.array_equal(ours[~regular], ref[~regular])          # 0, inf alike
    return float(np.max(np.abs(ours[regular] - ref[regular]) / np.spacing(np.abs(ref[regular]))))


def test_scalar_library_agrees_with_glibc_within_a_few_ulp(functions):
    _, native = functions
    xs = arguments()
    with np.errstate(over="ignore"):
        refs = {"exp": np.exp(xs), "expm1": np.expm1(xs), "tanh": np.tanh(xs)}
    out = evaluate(native, xs)
    for k, (name, ref) in enumerate(refs.items()):
        assert ulp_error(out[:, k], ref) <= ULP[name], name
    np.testing.assert_array_equal(out[:, 3], np.maximum(xs, 0.5))
    np.testing.assert_array_equal(out[:, 4], np.minimum(xs, 0.5))


def test_nan_propagates_through_exp_and_loses_in_fmin_fmax(functions):
    _, native = functions
    out = evaluate(native, np.array([np.nan]))[0]
    assert np.isnan(out[:3]).all()
    assert out[3] == 0.5 and out[4] == 0.5                        # C99: the NaN argument loses


def test_simd_library_equals_the_scalar_library_bitwise(functions):
    fn, native = functions
    lanes = native_lanes()
    if lanes == 1:
        pytest.skip("no AVX2 / AVX-512 on this CPU")
    simd = compile_native(fn.map(1), lanes=lanes)
    xs = arguments()
    xs = xs[: len(xs) // lanes * lanes].reshape(-1, lanes)
    scalar = evaluate(native, xs.ravel()).reshape(-1, lanes, 5)
    out, work = np.zeros((5, lanes)), simd.workspace()
    for row, expected in zip(xs, scalar):
        simd([np.ascontiguousarray(row), out], work)
        np.testing.assert_array_equal(out.T.view(np.int64), expected.view(np.int64))


def test_scalar_source_places_the_math_after_math_h():
    code = "#include <stdio.h>\n#include <math.h>\nint main(void) { return 0; }\n"
    placed = scalar_source(code)
    assert placed.index(SCALAR_MATH) == code.index("#include <math.h>") + len("#include <math.h>\n")
    with pytest.raises(ValueError, match="math.h"):
        scalar_source("int main(void) { return 0; }\n")
