"""The LuGre seal friction (stewart_dyn.hydraulics.lugre) and its exponential step
(stewart_dyn.sim.exponential): a force below break-away holds the rod at the pre-sliding
displacement F/sigma_0, steady sliding gives the Stribeck curve, the phi functions and an
ETDRK4 step are exact where they must be and of order 4, and the experiment plant's
multirate step with the LuGre seal converges to the same held model at a fine RK4 step."""

from __future__ import annotations

from dataclasses import replace

import decimal
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.hydraulics import ServoHydraulicCylinder, friction_force
from stewart_dyn.hydraulics.lugre import (LuGreFriction, bristle_decay, lugre_friction, steady_deflection,
                                          stribeck_level)
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.sim.exponential import etd_rk4_step, exponential_held_step, lawson_rk_step, phi_functions
from stewart_dyn.sim.integrators import TABLEAUX, held_step, rk_step
from stewart_dyn.sim.multirate import held_bristle_decay, held_dynamics, held_multibody_terms
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics, plant_step
from stewart_dyn.sim.state_layout import plant_state_labels

PARAMS = ServoHydraulicCylinder()
LUGRE = LuGreFriction()


@pytest.mark.parametrize("fraction", [0.05, 0.3])
def test_a_force_below_break_away_deflects_the_seal_elastically(fraction):
    """A 40 kg rod at rest, a force F = fraction F_S ramped in over 0.4 s and held: it comes
    to rest at z = F/sigma_0 (exactly, v = 0 there) and at the displacement of LuGre's
    quasi-static loading curve, dz/dx = 1 - sigma_0 z/F_S (the bristles slide a little while
    the rod moves), x = -(F_S/sigma_0) ln(1 - F/F_S), which is F/sigma_0 for F << F_S (2.6 %
    above it at 0.05 F_S)."""
    mass, push = 40.0, fraction * PARAMS.static_friction

    def rhs(t, s):
        x, v, z = s
        z_dot, force = lugre_friction(PARAMS, LUGRE, z, v)
        return [v, (push * min(t / 0.4, 1.0) - force) / mass, z_dot]

    sol = solve_ivp(rhs, (0.0, 0.6), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-10, atol=1e-14)
    x, v, z = sol.y[:, -1]
    elastic = push / LUGRE.bristle_stiffness
    assert abs(v) < 1e-9
    assert z == pytest.approx(elastic, rel=1e-6)
    assert x == pytest.approx(-LUGRE.presliding_displacement(PARAMS) * np.log1p(-fraction), rel=2e-3)
    if fraction < 0.1:
        assert x == pytest.approx(elastic, rel=0.03)
    assert LUGRE.presliding_displacement(PARAMS) == pytest.approx(30e-6)


def test_steady_sliding_gives_the_stribeck_curve():
    """At the steady deflection z = g(v) sign(v)/sigma_0 the bristles stand still and the
    force is g(v) sign(v) + sigma v, the tanh model's curve well above v_eps."""
    v = np.concatenate([-np.geomspace(1e-4, 1.0, 30), np.geomspace(1e-4, 1.0, 30)])
    z_dot, force = lugre_friction(PARAMS, LUGRE, steady_deflection(PARAMS, LUGRE, v), v)
    assert np.abs(z_dot).max() < 1e-15
    np.testing.assert_allclose(force, np.sign(v) * stribeck_level(PARAMS, v) + PARAMS.viscous_friction * v,
                               rtol=1e-12)
    fast = np.abs(v) > 10 * PARAMS.friction_smoothing_velocity
    np.testing.assert_allclose(force[fast], friction_force(PARAMS, v[fast]), rtol=1e-8)


@pytest.mark.parametrize("y", [0.0, -1e-9, -0.3, -0.999, -1.001, -7.0, -60.0])
def test_phi_functions_match_high_precision(y):
    ys = ca.SX.sym("y")
    values = np.array(ca.Function("phi", [ys], [ca.vertcat(*phi_functions(ys))])(y)).ravel()
    np.testing.assert_allclose(values, _phi_reference(y), rtol=1e-14, atol=0.0)


def _phi_reference(y: float) -> list[float]:
    r"""phi_0..3 at ``y`` in 80-digit decimal arithmetic (the standard library's correctly
    rounded exp and the recurrence :math:`\varphi_k = (\varphi_{k-1} - 1/(k-1)!)/y`; at 80
    digits the recurrence's cancellation at |y| = 1e-9 leaves more than 50)."""
    if y == 0.0:
        return [1.0, 1.0, 0.5, 1.0 / 6.0]
    ctx = decimal.Context(prec=80)
    yy = decimal.Decimal(y)                       # the float's exact binary value
    phi = [ctx.exp(yy)]
    for k in (1, 2, 3):
        phi.append(ctx.divide(ctx.subtract(phi[-1], ctx.divide(1, math.factorial(k - 1))), yy))
    return [float(p) for p in phi]


def _scalar_problem(rate: float):
    """x = [t, z]: t' = 1, z' = rate z + cos(t), the rate given to the step as its linear part."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [ca.vertcat(1.0, rate * x[1] + ca.cos(x[0])), u])
    decay = ca.Function("c", [x, u], [ca.SX(rate)])
    return f, decay


@pytest.mark.parametrize("rate", [-1e4, -3.0, 0.0])
def test_etd_step_integrates_a_forced_linear_row(rate):
    """z' = c z + cos t from z = 1: exact solution; one step of 1 ms at c h = -10 is exact
    to the forcing's quadrature (1e-10 of z), and the error falls at order 4 where c h is
    small (rate -3, 0: ratio > 14 per halving)."""
    f, decay = _scalar_problem(rate)

    def exact(t):
        if rate == 0.0:
            return 1.0 + np.sin(t)
        return np.exp(rate * t) + (rate * (np.exp(rate * t) - np.cos(t)) + np.sin(t)) / (rate**2 + 1.0)

    errors = []
    for steps in (4, 8):
        step = etd_rk4_step(f, decay, slice(1, 2), 0.4 / steps, steps)
        z = float(step([0.0, 1.0], 0.0)[0][1])
        errors.append(abs(z - exact(0.4)))
    if rate == -1e4:
        assert errors[1] < 1e-10
    else:
        assert errors[0] / errors[1] > 14.0


def test_config_rejects_the_seal_friction_where_it_does_not_apply():
    with pytest.raises(ConfigurationError, match="seal_friction"):
        PlantConfig.simulation(seal_friction=LUGRE)
    with pytest.raises(ConfigurationError, match="hydraulic_step"):
        PlantConfig.experiment(seal_friction=LUGRE, hydraulic_step="ros2")
    with pytest.raises(ConfigurationError, match="bristle_stiffness"):
        LuGreFriction(bristle_stiffness=-1.0)
    with pytest.raises(ConfigurationError, match="bristle_damping"):
        LuGreFriction(bristle_damping=-1.0)
    labels = plant_state_labels(PlantConfig.experiment(seal_friction=LUGRE))
    assert labels[-6:] == tuple(f"z.leg{j}" for j in range(1, 7)) and len(labels) == 12 + 30


def test_etd_step_on_a_sliding_seal_is_of_order_four():
    """A 40 kg rod sliding at 5 cm/s under 330 + 200 sin(40 t) N for 0.1 s (the bristles'
    rate a = sigma_0 v/g about 2.7e3 1/s: a h = 5.4 at 2 ms, where RK4 is unstable): the
    exponential step at 2, 1, 0.5, 0.25 ms against a Radau solution at rtol 1e-13; the
    velocity's error falls 16x per halving (measured 16.6, 16.3, 16.2)."""
    mass = 40.0
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)              # [t, position, v, z]
    z_dot, seal = lugre_friction(PARAMS, LUGRE, x[3], x[2])
    f = ca.Function("f", [x, u], [ca.vertcat(1.0, x[2], (330.0 + 200.0 * ca.sin(40.0 * x[0]) - seal) / mass,
                                             z_dot), u])
    decay = ca.Function("c", [x, u], [-bristle_decay(PARAMS, LUGRE, x[2])])

    def rhs(_t, s):
        rate, force = lugre_friction(PARAMS, LUGRE, s[3], s[2])
        return [1.0, s[2], (330.0 + 200.0 * np.sin(40.0 * s[0]) - force) / mass, rate]

    x0 = [0.0, 0.0, 0.05, float(steady_deflection(PARAMS, LUGRE, 0.05))]
    ref = solve_ivp(rhs, (0.0, 0.1), x0, method="Radau", rtol=1e-13, atol=1e-16).y[:, -1]
    errors = [abs(float(etd_rk4_step(f, decay, slice(3, 4), 0.1 / n, n)(x0, 0.0)[0][2]) - ref[2])
              for n in (50, 100, 200, 400)]
    assert errors[0] < 1e-8
    assert all(a / b > 14.0 for a, b in zip(errors, errors[1:]))


def test_multirate_exponential_step_converges_to_the_held_model(platform):
    """One 10 ms period of the experiment plant with the LuGre seal, legs sliding at 5-10 cm/s
    (the bristles' rate up to about 5e3 1/s): the exponential held step at 1/2, 1/4, 1/8 ms
    against the same held model by RK4 at 1/128 ms (itself within 7e-8 m/s of 1/256 ms). The
    hydraulics' clips and fades make the convergence irregular (measured 4.8x, 11x per
    halving in the platform rates): > 3x per halving, and 1/8 ms within 3e-8 m."""
    sym = build_symbolic_model(platform)
    config = PlantConfig.experiment(seal_friction=LUGRE)
    rng = np.random.default_rng(3)
    q = platform.home_pose + rng.normal(0.0, 0.01, 6)
    qs = ca.SX.sym("q", 6)
    leg_rates = np.array([0.08, -0.06, 0.05, -0.1, 0.07, -0.05])
    qd = np.linalg.solve(np.array(ca.Function("J", [qs], [sym["jacobian"](qs)])(q)), leg_rates)
    z = np.tile([0.0, 0.0, 9e6, 12e6], 6)
    z[0::4] = leg_rates / 0.45                       # the spool of the no-load velocity
    x0 = np.concatenate([q, qd, z, steady_deflection(PARAMS, LUGRE, leg_rates)])
    u = 10.0 * leg_rates / 0.45
    slow, fast = held_multibody_terms(sym, platform, config, 1e-3), held_dynamics(config)
    reference = np.array(held_step(slow, fast, 1e-3 / 128, 128, 10)(x0, u)[0]).ravel()
    rate_errors, pose_errors = [], []
    for inner in (2, 4, 8):
        step = exponential_held_step(slow, fast, *held_bristle_decay(config), 1e-3 / inner, inner, 10)
        x = np.array(step(x0, u)[0]).ravel()
        rate_errors.append(np.abs(x[6:12] - reference[6:12]).max())
        pose_errors.append(np.abs(x[:6] - reference[:6]).max())
    assert rate_errors[0] / rate_errors[1] > 3.0 and rate_errors[1] / rate_errors[2] > 3.0
    assert pose_errors[2] < 3e-8


def test_default_plant_has_no_bristle_states():
    config = PlantConfig.experiment()
    assert config.seal_friction is None and config.n_cylinder_states == 24
    assert replace(config, seal_friction=LUGRE).n_cylinder_states == 30


OMEGA, RATE = 750.0, 3000.0          # an oil-column mode (rad/s) and a sliding bristle's rate (1/s)


def _oscillator_and_bristle():
    """``(f, decay, A)``: ``[v, w, z]`` with v, w an undamped oscillator at :data:`OMEGA` and
    z a bristle driven by v, z' = v - RATE z; ``A`` its (linear) matrix."""
    A = np.array([[0.0, 1.0, 0.0], [-OMEGA**2, 0.0, 0.0], [1.0, 0.0, -RATE]])
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [ca.mtimes(ca.DM(A), x), u])
    return f, ca.Function("c", [x, u], [ca.SX(-RATE)]), A


def test_lawson_rk6_step_is_of_order_six_beside_a_stiff_row():
    """An oscillator at 750 rad/s driving a bristle of rate 3000 1/s over 4 ms: Lawson's RK6
    at 1/2, 1/4, 1/8 ms against the matrix exponential; the error falls about 2^6 = 64x per
    halving (measured 59, 62), where RK6 itself, at a h = 1.5, 0.75, 0.375, is of no use at
    the first step (the exact solution of a x' = -a x row is not its quadrature's)."""
    from scipy.linalg import expm
    f, decay, A = _oscillator_and_bristle()
    x0 = np.array([1e-3, 0.0, 0.0])
    exact = expm(A * 4e-3) @ x0
    errors = [np.abs(np.array(lawson_rk_step(f, decay, slice(2, 3), 4e-3 / n, n)(x0, 0.0)[0]).ravel()
                     - exact).max() for n in (8, 16, 32)]
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(50.0 < r < 70.0 for r in ratios), ratios
    assert errors[-1] < 2e-9 * OMEGA * x0[0]          # of the rate's amplitude (measured 1.3e-9)


def test_lawson_step_without_a_rate_is_the_explicit_method():
    """Rates 0: Lawson's form is Butcher's RK6 itself (the same stages; within rounding)."""
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [ca.vertcat(x[1], -ca.sin(x[0]) + u, x[0] * x[1] - x[2]), u])
    zero = ca.Function("c", [x, u], [ca.SX(0.0)])
    x0 = np.array([0.3, -0.2, 0.1])
    got = np.array(lawson_rk_step(f, zero, slice(2, 3), 0.05, 4)(x0, 0.5)[0]).ravel()
    want = np.array(rk_step(f, 0.05, 4, "rk6")(x0, 0.5)[0]).ravel()
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize("stiffness", [2.5, 10.0])
def test_lawson_steady_deflection_is_its_quadratures(stiffness):
    """A bristle sliding at a constant 0.1 m/s, a h = ``stiffness``: repeated Lawson RK6 steps
    settle at z = h v S / (1 - e^{-ah}) with S = sum_i b_i e^{-(1 - c_i) a h} (the method's
    quadrature of the forcing), not at v / a: 0.02 % above it at a h = 2.5, 13 % at 10 (the
    module docstring's caveat; 0.7 % at 5, 44 % at 15); stable either way."""
    h, v, rate = 1e-3, 0.1, stiffness / 1e-3
    x, u = ca.SX.sym("x", 1), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [v - rate * x, u])
    step = lawson_rk_step(f, ca.Function("c", [x, u], [ca.SX(-rate)]), slice(0, 1), h, 200)
    z = float(step(0.0, 0.0)[0])
    A, b = TABLEAUX["rk6"]
    S = sum(w * math.exp(-(1.0 - sum(row)) * stiffness) for row, w in zip(A, b))
    assert z == pytest.approx(h * v * S / -math.expm1(-stiffness), rel=1e-12)
    assert z * rate / v == pytest.approx({2.5: 1.0002, 10.0: 1.1302}[stiffness], abs=1e-4)


def test_lugre_plant_with_rk6_takes_the_lawson_step(platform):
    """``seal_friction`` with ``hydraulic_step="rk6"``: the plant's period is
    :func:`exponential_held_step` with Lawson's RK6, to the bit, and not ETDRK4."""
    sym = build_symbolic_model(platform)
    config = PlantConfig.experiment(seal_friction=LUGRE, hydraulic_step="rk6", plant_dt=5e-4)
    slow, fast = held_multibody_terms(sym, platform, config, config.multibody_dt), held_dynamics(config)
    parts = (slow, fast, *held_bristle_decay(config), config.plant_dt, 2, 10)
    lawson, etd = exponential_held_step(*parts, "rk6"), exponential_held_step(*parts, "rk4")
    period = plant_step(sym, platform, config, continuous_dynamics(sym, platform, config))
    x = np.concatenate([platform.home_pose, np.full(6, 0.01), np.tile([0.1, 0.0, 9e6, 12e6], 6), np.zeros(6)])
    u = np.full(6, 1.0)
    got = np.array(period(x, u)[0]).ravel()
    np.testing.assert_array_equal(got, np.array(lawson(x, u)[0]).ravel())
    assert np.abs(got - np.array(etd(x, u)[0]).ravel()).max() > 1e-12
    with pytest.raises(ValueError, match="exponential step"):
        exponential_held_step(*parts, "ros2")
