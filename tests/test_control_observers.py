"""Observers and controllers in the time domain: constant perturbations (analytic steady
states), saturated transients, the SMC velocity filter, and the step-function interface."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.control import (CONTROLLERS, N_PARAMS, N_REFERENCE, build_controller, gains_from_lambda,
                                 sliding_observer, sliding_perturbation_observer, smcspo)
from stewart_dyn.control.controllers import sliding_mode_controller
from stewart_dyn.control.design import min_observer_layer
from stewart_dyn.control.single_cylinder import CylinderPlant, SineReference, simulate
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.model.nominal import NominalModel

LAM, PSI = 20.0, 6.0   # rad/s, m/s^2 (constant perturbation)


def inertial_gains(eps_o: float = 0.01, eps_s: float = 2.0, mode: str = "paper", **kw):
    """Gains (the paper's Eq. 18 unless ``mode``) on a nominal model without damping, so
    that Psi is exactly the load / M."""
    return gains_from_lambda(LAM, eps_o=eps_o, eps_s=eps_s, beta=1.0, nominal=NominalModel.uniform(100, 1e-9, 3000, 2000),
                             mode=mode, **kw)


def constant_load_plant(psi: float = PSI) -> CylinderPlant:
    return CylinderPlant(b_eq=1e-9, gravity_force=-100.0 * psi, coulomb_force=0.0,
                         disturbance_amplitude=0.0, sensor_resolution=0.0)


def run(controller, t_end=3.0, psi=PSI):
    return simulate(controller, constant_load_plant(psi), lambda t: np.zeros(N_REFERENCE), t_end)


def test_spo_estimates_constant_perturbation_without_error():
    g = inertial_gains()
    res = run(sliding_perturbation_observer(g))
    d = res.diag
    np.testing.assert_allclose(d["psi_hat"][-1], PSI, rtol=1e-8)
    np.testing.assert_allclose(res.psi_actual[-1], PSI, rtol=1e-8)
    np.testing.assert_allclose(d["x1_tilde"][-1], 0.0, atol=1e-10)
    np.testing.assert_allclose(d["x2_hat"][-1] - res.ld[-1], 0.0, atol=1e-8)


def test_so_does_not_estimate_the_perturbation():
    """The SO has no perturbation state: the constant perturbation remains as the analytic
    steady-state biases x~1 = -Psi/L2, x~2 = -L1 Psi/L2 = -Psi/lambda_d."""
    g = inertial_gains()
    c = sliding_observer(g)
    assert "psi_hat" not in c.diag_names and c.nx == 18   # x1_hat, x2_hat, sigma_hat
    res = run(c)
    l2 = g.k2 / g.eps_o
    np.testing.assert_allclose(res.diag["x1_tilde"][-1], -PSI / l2, rtol=1e-8)
    np.testing.assert_allclose(res.diag["x2_hat"][-1] - res.ld[-1], -PSI / LAM, rtol=1e-8)


def test_closed_loop_steady_state_errors():
    """SMCSPO (beta = 1) rejects a constant perturbation; beta = 0 and SMC leave the
    boundary-layer error e = Psi / (c K/eps_s) = Psi / lambda_d^2."""
    g = inertial_gains()
    e = {name: run(c, 4.0).error[-1] for name, c in (
        ("smcspo", smcspo(g)), ("beta0", smcspo(g.with_changes(beta=0.0))),
        ("smc", sliding_mode_controller(g)))}
    np.testing.assert_allclose(e["smcspo"], 0.0, atol=1e-9)
    np.testing.assert_allclose(e["beta0"], PSI / LAM ** 2, rtol=1e-7)
    np.testing.assert_allclose(e["smc"], PSI / LAM ** 2, rtol=1e-7)


def test_perturbation_step_peak_matches_linear_theory():
    """A step of Psi inside the layer: peak |x~1| = 2 e^-2 Psi / lambda_d^2 (2 % for sampling)."""
    g = inertial_gains(eps_o=1.2 * min_observer_layer(PSI, LAM), eps_s=1.0)
    res = run(sliding_perturbation_observer(g), 1.0)
    peak = np.abs(res.diag["x1_tilde"][:, 0]).max()
    assert peak == pytest.approx(min_observer_layer(PSI, LAM), rel=0.03)
    assert peak < g.eps_o


def test_saturated_observer_recovers_from_a_step_beyond_the_layer():
    """With eps_o at 70 % of the linear peak the SPO leaves the layer, slides back and
    still converges to the perturbation (the saturating branch of Eq. 16 is exercised)."""
    g = inertial_gains(eps_o=0.7 * min_observer_layer(PSI, LAM), eps_s=1.0)
    res = run(sliding_perturbation_observer(g), 3.0)
    x1t = res.diag["x1_tilde"][:, 0]
    assert np.abs(x1t).max() > 2.0 * g.eps_o
    np.testing.assert_allclose(res.diag["psi_hat"][-1], PSI, rtol=1e-6)


def test_smc_velocity_filter_is_first_order():
    g = inertial_gains(tau_v=0.05)
    c = sliding_mode_controller(g)
    a = np.exp(-g.dt / g.tau_v)
    v_slope = 0.1
    x = c.initial_state(np.zeros(6))
    for k in range(1, 30):
        x, _, diag = c.simulate_step(x, np.full(6, v_slope * k * g.dt), np.zeros(N_REFERENCE))
        np.testing.assert_allclose(c.diag_dict(diag)["x2_hat"], v_slope * (1 - a ** k), rtol=1e-12)
    raw = sliding_mode_controller(inertial_gains())
    x = raw.initial_state(np.zeros(6))
    x, _, diag = raw.simulate_step(x, np.full(6, 0.002), np.zeros(N_REFERENCE))
    np.testing.assert_allclose(raw.diag_dict(diag)["x2_hat"], 0.2, rtol=1e-12)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_step_function_interface(name):
    g = gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=NominalModel.uniform(100, 2000, 3000, 2000))
    c = build_controller(name, g)
    f = c.step
    assert f.name_in() == ["x", "y", "r", "p"] and f.name_out() == ["x_next", "u", "diag"]
    assert [f.size1_in(i) for i in range(1, 4)] == [6, N_REFERENCE, N_PARAMS]
    assert c.init.name_in() == ["y0", "r0", "p"] and c.init.name_out() == ["x0"]
    assert c.nd == 6 * len(c.diag_names) and c.dt == 0.01
    assert "ubar" in c.diag_names and "x2_hat" in c.diag_names
    x0 = c.initial_state(np.full(6, 0.7))
    np.testing.assert_array_equal(x0[:6], 0.7)
    # batched evaluation (as in a compiled rollout) equals the single calls
    rng = np.random.default_rng(3)
    X, Y, R = rng.normal(size=(c.nx, 4)) * 0.01, rng.normal(size=(6, 4)) * 0.01, rng.normal(size=(N_REFERENCE, 4))
    out = f.map(4)(X, Y, R, np.tile(c.params[:, None], 4))
    for k in range(4):
        single = c.simulate_step(X[:, k], Y[:, k], R[:, k])
        for o, s in zip(out, single):
            np.testing.assert_allclose(np.asarray(o)[:, k], s, rtol=1e-13, atol=1e-15)
    # the plant embeds the SX function in an MX graph
    mx = [ca.MX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]
    g_mx = ca.Function("wrapped", mx, f(*mx))
    np.testing.assert_allclose(np.asarray(g_mx(X[:, 0], Y[:, 0], R[:, 0], c.params)[1]).ravel(),
                               c.simulate_step(X[:, 0], Y[:, 0], R[:, 0])[1], rtol=1e-14)


def test_command_mapping_direction_and_saturation():
    """Eq. 5: U_A = (M a3 ubar + C x2_hat)/K_SV with K_SV of the estimated direction of
    motion (the one criterion, with hysteresis, kept as the last six states); the observer
    is driven by the applied (saturated) ubar."""
    nom = NominalModel.uniform(100.0, 2000.0, 3000.0, 2000.0)
    g = gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=nom, u_max=10.0)
    c = sliding_perturbation_observer(g)   # ubar = ldd_d / alpha3 (feed-forward)
    assert c.nx == 24
    r = np.zeros(N_REFERENCE)
    r[12:18] = 2.0
    # (previous direction, x2_hat) -> column: inside the hysteresis band the state is kept
    for sigma, x2, k_sv in ((1.0, 0.0, 3000.0), (0.0, 0.0, 2000.0), (0.0, 1.5e-3, 2000.0),
                            (0.0, 3e-3, 3000.0), (1.0, -3e-3, 2000.0)):
        x = np.zeros(24)
        x[6:12], x[18:] = x2, sigma
        x_next, u, diag = c.simulate_step(x, np.zeros(6), r)
        np.testing.assert_allclose(u, (100.0 * 2.0 + 2000.0 * x2) / k_sv, rtol=1e-12)
        np.testing.assert_array_equal(x_next[18:], k_sv == 3000.0)
        np.testing.assert_allclose(c.diag_dict(diag)["ubar"], 2.0 / g.alpha3, rtol=1e-12)
    r[12:18] = 1000.0                          # 100 kN demanded > 30 kN available
    x = np.zeros(24)
    x[6:12], x[18:] = 0.1, 1.0               # x2_hat = 0.1 m/s, expanding
    _, u, diag = c.simulate_step(x, np.zeros(6), r)
    np.testing.assert_allclose(u, 10.0)
    np.testing.assert_allclose(c.diag_dict(diag)["ubar"], (3000.0 * 10 - 2000.0 * 0.1) / (100.0 * g.alpha3))
    # the initial direction follows the reference's first rate
    r0 = np.zeros(N_REFERENCE)
    r0[6:12] = [-0.1, 0.1, 0, -0.1, 0.1, 0]
    np.testing.assert_array_equal(c.initial_state(np.zeros(6), r0)[18:], [0, 1, 1, 0, 1, 1])


def test_unknown_controller_and_bad_params():
    g = inertial_gains()
    with pytest.raises(ConfigurationError, match="unknown controller"):
        build_controller("pid", g)
    with pytest.raises(ConfigurationError, match="params has 3 entries"):
        smcspo(g).with_params(np.zeros(3))


def test_gravity_feedforward_adds_the_holding_force_to_eq5():
    """gravity_ff = 1: U_A = (M a3 ubar + C v + f_g)/K_SV for SMC and the SPO family, with the
    observer driven by the ubar the command realises after the load term; gravity_ff = 0:
    the holding force in r is ignored (the paper's Eq. 5)."""
    nom = NominalModel.uniform(100.0, 2000.0, 3000.0, 2000.0)
    r = np.zeros(N_REFERENCE)
    r[12:18], r[18:] = 2.0, 450.0                      # ldd_d (m/s^2), f_g (N)
    for ff in (False, True):
        g = gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=nom, gravity_ff=ff)
        spo = sliding_perturbation_observer(g)         # ubar = ldd_d / alpha3
        x = spo.initial_state(np.zeros(6), r)
        _, u, diag = spo.simulate_step(x, np.zeros(6), r)
        np.testing.assert_allclose(u, (100.0 * 2.0 + 450.0 * ff) / 3000.0, rtol=1e-12)
        np.testing.assert_allclose(spo.diag_dict(diag)["ubar"], 2.0 / g.alpha3, rtol=1e-12)
        smc = sliding_mode_controller(g)               # at rest on the reference: ubar = ldd_d / alpha3
        _, u, _ = smc.simulate_step(smc.initial_state(np.zeros(6), r), np.zeros(6), r)
        np.testing.assert_allclose(u, (100.0 * 2.0 + 450.0 * ff) / 3000.0, rtol=1e-12)


def test_smc_static_error_under_gravity_and_its_feedforward():
    """On a force-driven cylinder carrying a weight F, the bare SMC (Eq. 27) settles at
    e = -F/(M lambda_d^2) (boundary layer: s = eps_s Psi / K, e = s / c); with the weight as
    holding force in r the gravity feed-forward removes the offset."""
    plant = CylinderPlant(k_sv_retraction=3000.0, gravity_force=981.0, coulomb_force=0.0,
                          disturbance_amplitude=0.0, sensor_resolution=0.0)
    for ff, expected in ((False, -981.0 / (100.0 * LAM ** 2)), (True, 0.0)):
        g = gains_from_lambda(LAM, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=plant.nominal(), gravity_ff=ff)
        ref = SineReference(amplitude=0.0, holding_force=981.0)
        res = simulate(sliding_mode_controller(g), plant, ref, 4.0)
        np.testing.assert_allclose(res.error[-1], expected, atol=1e-9)
