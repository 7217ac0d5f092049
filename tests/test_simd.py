"""SIMD across trajectories (stewart_dyn.sim.simd, stewart_dyn.sim.batch): each lane of the SIMD
library computes what the scalar library (and CasADi's own evaluation) computes."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.sim.batch import lane_groups, lane_plan
from stewart_dyn.sim.compiled import compile_native
from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simd import MATH_1, MATH_2, native_lanes, rewrite_ternaries, wide_lanes
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.trajectory import pose_sine

LANES = 4


def test_parenthesised_conditionals_become_lane_selects():
    code = ("  w15  = (w15?w19:0);\n"
            "  for (i=0; i<6; ++i) (*rr++)  = ((*cr++)?cs[i]:0);\n"
            "  a0=arg[0]? arg[0][0] : 0;\n"
            "  casadi_copy(arg[1] ? arg[1]+6 : 0, 6, w1);\n")
    assert rewrite_ternaries(code) == ("  w15  = (casadi_sel(w15,w19,0));\n"
                                       "  for (i=0; i<6; ++i) (*rr++)  = (casadi_sel((*cr++),cs[i],0));\n"
                                       "  a0=arg[0]? arg[0][0] : 0;\n"
                                       "  casadi_copy(arg[1] ? arg[1]+6 : 0, 6, w1);\n")


def test_lane_groups_cover_each_trajectory_once():
    for n in range(12):
        groups, singles = lane_groups(n, LANES)
        covered = sorted(set(np.concatenate(groups + [np.array(singles, dtype=int)]).tolist()))
        assert covered == list(range(n))
        assert all(len(g) == LANES for g in groups) and len(singles) <= LANES // 2


def test_lane_plan_puts_wide_groups_where_they_end_the_batch_sooner():
    """Two threads, 4 and 8 lanes: 8 trajectories as 4 + 4 (both threads busy), 12 as 8 + 4,
    16 as 8 + 8, 40 as four groups of 8 and two of 4; 3 as one padded group of 4, 2 scalar
    (:func:`lane_groups`' remainder rule); every trajectory once, a wide group never padded."""
    def widths(n, threads=2):
        groups, singles = lane_plan(n, 4, threads, 8)
        covered = sorted(np.concatenate(groups + [np.array(singles, dtype=int)]).tolist())
        assert sorted(set(covered)) == list(range(n))
        assert all(len(set(g.tolist())) == 8 for g in groups if len(g) == 8)
        return [len(g) for g in groups], len(singles)

    assert widths(8) == ([4, 4], 0) and widths(12) == ([8, 4], 0) and widths(16) == ([8, 8], 0)
    assert widths(40) == ([8, 8, 8, 8, 4, 4], 0) and widths(3) == ([4], 0) and widths(2) == ([], 2)
    assert widths(16, threads=1) == ([8, 8], 0) and widths(8, threads=1) == ([8], 0)
    for threads in (1, 2, 3, 8):              # the plan of every k (the docstring's search window)
        for n in range(0, 200, 7):
            groups, singles = lane_plan(n, 4, threads, 8)
            best = min(_every_plan(n, threads), key=lambda plan: (round(plan[0], 9), plan[1]))
            assert sum(len(g) == 8 for g in groups) == best[1], (n, threads)
    g_none, s_none = lane_plan(13, 4, 2, None)
    g_ref, s_ref = lane_groups(13, 4)
    assert [g.tolist() for g in g_none] == [g.tolist() for g in g_ref] and s_none == s_ref


def _every_plan(n, threads):
    """``(makespan, k)`` of every number k of 8-lane groups, 4 lanes for the rest (lane_plan's model)."""
    from stewart_dyn.sim.batch import WIDE_SPEEDUP, _makespan
    out = []
    for k in range(n // 8 + 1):
        groups, singles = lane_groups(n - 8 * k, 4)
        out.append((_makespan([2 / WIDE_SPEEDUP] * k + [1.0] * len(groups) + [0.5] * len(singles), threads), k))
    return out


@pytest.mark.skipif(native_lanes("float64") <= LANES, reason="no float64 lanes wider than 4 on this CPU")
def test_default_lanes_run_large_batches_in_wide_groups_to_the_bit(platform):
    """At the default width a batch of 12 runs as 8 + 4 (the wide build made on the way), a
    batch of 3 at 4 lanes only; every trajectory as with ``lanes=4``, bit for bit."""
    hold = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / 6546.0
    rng = np.random.default_rng(4)
    ref = pose_sine(platform, np.arange(0.0, 0.3, 0.01), rng.uniform(0.0, 0.02, (12, 6)), rng.uniform(0.2, 0.5, (12, 6)))
    loops = {lanes: ClosedLoop(platform, PlantConfig.simulation(), leg_pd_controller(20.0, 0.5, feedforward=hold),
                               chunk=10, lanes=lanes, threads=2) for lanes in (None, LANES)}
    auto = loops[None]
    assert auto.lanes == LANES and auto.wide_lanes == wide_lanes() == native_lanes("float64")
    assert loops[LANES].wide_lanes is None
    auto.run(pose_sine(platform, np.arange(0.0, 0.1, 0.01), np.full((3, 6), 0.01), np.full((3, 6), 0.5)))
    assert set(auto._lane_builds) == {LANES}
    a, b = auto.run(ref, seed=2), loops[LANES].run(ref, seed=2)
    assert set(auto._lane_builds) == {LANES, auto.wide_lanes}
    for name in ("y", "l", "u", "x"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def every_operation() -> ca.Function:
    """A function using every math function of the prelude, comparisons, logic, if_else."""
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    pos = 0.5 + ca.fabs(a)                                    # in every domain below
    terms = [ca.sqrt(pos), ca.sin(a), ca.cos(a), ca.tan(0.3 * a), ca.asin(0.5 * ca.tanh(a)),
             ca.acos(0.5 * ca.tanh(b)), ca.atan(a), ca.exp(0.1 * a), ca.log(pos), ca.tanh(a),
             ca.sinh(0.1 * a), ca.cosh(0.1 * a), ca.floor(3 * a), ca.ceil(3 * a), ca.erf(a),
             ca.log1p(pos), ca.expm1(0.1 * a), ca.cbrt(a) if hasattr(ca, "cbrt") else a,
             ca.fmin(a, b), ca.fmax(a, b), ca.power(pos, b), ca.atan2(a, b), ca.fmod(a, pos),
             ca.copysign(a, b), ca.hypot(a, b) if hasattr(ca, "hypot") else b,
             a < b, a <= b, a > b, a >= b, a == b, a != b, ca.logic_not(a < b),
             ca.logic_and(a < b, b < c), ca.logic_or(a < b, b < c),
             ca.if_else(a < b, a * c, b / c), ca.if_else(b > c, ca.sin(b), ca.cos(c), True),
             ca.mmax(x), ca.mmin(x), ca.fabs(a - b)]
    return ca.Function("every_operation", [x], [ca.vertcat(*terms)])


def test_every_supported_operation_matches_casadi_lane_by_lane():
    assert {"sqrt", "tanh", "floor"} <= set(MATH_1) and {"pow", "atan2"} <= set(MATH_2)
    fn = every_operation()
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, (LANES, 3))
    X[1, 1] = X[1, 0]                               # a tie: ==, <=, >= and fmin/fmax
    X[2] = [0.0, -0.0, 1.0]                         # signed zeros
    vec = compile_native(fn, lanes=LANES)
    out = np.empty((fn.size1_out(0), LANES))
    vec([np.ascontiguousarray(X.T), out], vec.workspace())
    expected = np.stack([np.asarray(fn(x)).ravel() for x in X], axis=1)
    np.testing.assert_allclose(out, expected, rtol=1e-14, atol=1e-300)


def test_nan_is_ignored_by_fmax_and_fmin_as_in_c99():
    x = ca.SX.sym("x", 2)
    fn = ca.Function("nan_rules", [x], [ca.vertcat(ca.fmax(x[0], x[1]), ca.fmin(x[0], x[1]))])
    vec = compile_native(fn, lanes=LANES)
    X = np.array([[np.nan, 1.0], [1.0, np.nan], [np.nan, np.nan], [2.0, -3.0]])
    out = np.empty((2, LANES))
    vec([np.ascontiguousarray(X.T), out], vec.workspace())
    np.testing.assert_array_equal(out.T, [[1, 1], [1, 1], [np.nan, np.nan], [2, -3]])


@pytest.mark.parametrize("kind", ["simulation", "experiment"])
def test_simd_rollout_equals_scalar_rollout_bitwise(platform, kind):
    """Without fused multiply-adds (compiled.CFLAGS) every lane rounds as the scalar code
    does: a trajectory's result does not depend on its lane, group or batch."""
    config = PlantConfig.simulation() if kind == "simulation" else PlantConfig.experiment()
    hold = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / 6546.0
    t = np.arange(0.0, 0.5, 0.01)
    n = 7                                          # one group of 4, a padded one of 3
    rng = np.random.default_rng(1)
    amp = rng.uniform(0.0, 1.0, (n, 6)) * np.array([0.02, 0.02, 0.02, 0.03, 0.03, 0.03])
    ref = pose_sine(platform, t, amp, rng.uniform(0.2, 0.5, (n, 6)))
    runs = {}
    for lanes in (1, LANES):
        loop = ClosedLoop(platform, config, leg_pd_controller(20.0, 0.5 if kind == "simulation" else 0.0,
                                                              feedforward=hold), chunk=20, lanes=lanes)
        runs[lanes] = loop.run(ref, seed=3)
    a, b = runs[1], runs[LANES]
    assert a.status.tolist() == b.status.tolist() == [0] * n
    for name in ("y", "l", "u", "leg_force", "x"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)


def test_code_outside_the_simd_subset_falls_back_to_scalar_with_a_warning(platform, monkeypatch):
    from stewart_dyn.sim import compiled
    from stewart_dyn.core.exceptions import StewartDynWarning
    monkeypatch.setattr(compiled, "lane_source",
                        lambda code, lanes, precision="float64": "#error not vectorisable\n" + code)
    hold = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / 6546.0
    ref = pose_sine(platform, np.arange(0.0, 0.2, 0.01), np.full((4, 6), 0.01), np.full((4, 6), 0.5))
    runs = {}
    for lanes in (1, LANES):
        loop = ClosedLoop(platform, PlantConfig.simulation(), leg_pd_controller(20.0, 0.5, feedforward=hold),
                          chunk=10, lanes=lanes)
        if lanes > 1:
            with pytest.warns(StewartDynWarning, match="SIMD build .* failed, running scalar code"):
                runs[lanes] = loop.run(ref)
        else:
            runs[lanes] = loop.run(ref)
    np.testing.assert_array_equal(runs[LANES].x, runs[1].x)
