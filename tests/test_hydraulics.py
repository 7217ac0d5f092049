"""Tests of the cylinder models (stewart_dyn.hydraulics) against hand calculations.

The reference values are computed here from the cylinder geometry and the orifice law,
independently of the package (areas from the diameters, the orifice coefficient from the
valve rating, the flow and load-pressure balances of an asymmetric cylinder solved in
closed form). Time responses are integrated with a fixed-step RK4 built here in CasADi.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.hydraulics import (NominalCylinder, ServoHydraulicCylinder, equilibrium_state,
                                    friction_force, hydraulic_derivatives,
                                    mass_load_derivatives, next_direction, nominal_force, rk4_max_step,
                                    steady_motion, stiffness_hint, valve_flows)

# Hand values for the default cylinder: 63 mm bore, 36 mm rod, 40 L/min at 3.5 MPa per land.
BORE, ROD = 0.063, 0.036
A_A = math.pi / 4 * BORE**2                      # 3.1172e-3 m^2
A_B = math.pi / 4 * (BORE**2 - ROD**2)           # 2.0994e-3 m^2
ALPHA = 1 - (ROD / BORE) ** 2                    # 0.67347
K_V = (40e-3 / 60) / math.sqrt(3.5e6)            # 3.5635e-7 m^3/(s sqrt(Pa))
P_S, P_T = 21e6, 0.3e6

# An ideal orifice-only cylinder: no leakage, no friction (hand formulas assume both).
IDEAL = ServoHydraulicCylinder(valve_leakage=0.0, internal_leakage=0.0, coulomb_friction=0.0,
                               static_friction=0.0, viscous_friction=0.0)


def rk4_rollout(params: ServoHydraulicCylinder, s0: np.ndarray, commands: np.ndarray,
                h: float, mass: float | None = None, load: float = 0.0) -> np.ndarray:
    """States (n_state, N) after each of N RK4 steps of size ``h``, command per step.

    With ``mass`` the rig (cylinder + point mass against ``load``); without, the cylinder
    alone held at mid-stroke and at rest (x = 0, v = 0)."""
    n = 4 if mass is None else 6
    s, u = ca.SX.sym("s", n), ca.SX.sym("u")

    def rhs(z: ca.SX) -> ca.SX:
        if mass is None:
            return hydraulic_derivatives(params, z, u, 0.0, 0.0)[0]
        return mass_load_derivatives(params, z, u, mass, load)

    k1 = rhs(s)
    k2 = rhs(s + h / 2 * k1)
    k3 = rhs(s + h / 2 * k2)
    k4 = rhs(s + h * k3)
    step = ca.Function("rk4_step", [s, u], [s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    commands = np.asarray(commands, dtype=float)
    return np.array(step.mapaccum("rollout", commands.size)(s0, commands[None, :]))


def hand_steady_motion(spool: float, load: float) -> tuple[float, float, float]:
    """Velocity, p_A, p_B of steady motion of the ideal cylinder (closed form).

    Expansion (spool > 0): Q = K x sqrt(p_s - p_A) = A_A v into A,
    K x sqrt(p_B - p_t) = A_B v out of B, p_A A_A - p_B A_B = F, so with
    c = (A_A v / (K x))^2:  p_A = p_s - c,  p_B = p_t + alpha^2 c,
    c = (p_s - alpha p_t - F/A_A) / (1 + alpha^3).
    Retraction (spool < 0): p_A = p_t + c, p_B = p_s - alpha^2 c,
    c = (alpha p_s - p_t + F/A_A) / (1 + alpha^3), v < 0.
    """
    x = abs(spool)
    if spool > 0:
        c = (P_S - ALPHA * P_T - load / A_A) / (1 + ALPHA**3)
        p_a, p_b = P_S - c, P_T + ALPHA**2 * c
    else:
        c = (ALPHA * P_S - P_T + load / A_A) / (1 + ALPHA**3)
        p_a, p_b = P_T + c, P_S - ALPHA**2 * c
    v = math.copysign(K_V * x * math.sqrt(c) / A_A, spool)
    return v, p_a, p_b


def test_geometry_and_valve_coefficient() -> None:
    p = ServoHydraulicCylinder()
    assert p.piston_area == pytest.approx(3.11725e-3, rel=1e-5)
    assert p.annulus_area == pytest.approx(A_B, rel=1e-12)
    assert p.area_ratio == pytest.approx(0.673469, rel=1e-6)
    assert p.orifice_coefficient == pytest.approx(K_V, rel=1e-12)
    # 40 L/min through one fully open land at 3.5 MPa (regularisation < 1e-3 there).
    q_a, _ = valve_flows(IDEAL, 1.0, P_S - 3.5e6, P_T)
    assert q_a == pytest.approx(40e-3 / 60, rel=1e-3)


@pytest.mark.parametrize("spool", [1.0, 0.5, -0.5, -1.0])
@pytest.mark.parametrize("load", [0.0, 20e3, -10e3])
def test_steady_motion_matches_orifice_hand_calculation(spool: float, load: float) -> None:
    v_hand, pa_hand, pb_hand = hand_steady_motion(spool, load)
    solved = steady_motion(IDEAL, spool, load)
    assert solved.velocity == pytest.approx(v_hand, rel=1e-3)
    assert solved.p_a == pytest.approx(pa_hand, rel=1e-3)
    assert solved.p_b == pytest.approx(pb_hand, rel=1e-3)

    # The same from a time response: 50 kg pushed against the load from rest, 0.3 s.
    x0 = -0.2 if spool > 0 else 0.2
    s0 = np.array([spool, 0.0, 0.5 * (P_S + P_T), 0.5 * (P_S + P_T), x0, 0.0])
    out = rk4_rollout(IDEAL, s0, np.full(30000, spool * 10.0), 1e-5, mass=50.0, load=load)
    xv, _, p_a, p_b, _, v = out[:, -1]
    assert v == pytest.approx(v_hand, rel=5e-4)
    assert (p_a, p_b) == pytest.approx((pa_hand, pb_hand), rel=5e-4)
    # Continuity, v = Q/A, with the flow from the orifice law at the simulated pressures.
    q_in = K_V * abs(xv) * math.sqrt(P_S - p_a if spool > 0 else P_S - p_b)
    assert abs(v) == pytest.approx(q_in / (A_A if spool > 0 else A_B), rel=5e-4)


def test_no_load_retraction_is_sqrt_alpha_times_expansion() -> None:
    # With p_t = 0 the hand formulas give v_r / v_e = sqrt(alpha) for a symmetric valve.
    p = dataclasses.replace(IDEAL, tank_pressure=0.0)
    ratio = -steady_motion(p, -1.0).velocity / steady_motion(p, 1.0).velocity
    assert ratio == pytest.approx(math.sqrt(ALPHA), rel=1e-4)


@pytest.mark.parametrize("command", [10.0, -10.0])
def test_stall_force(command: float) -> None:
    p = ServoHydraulicCylinder()                 # defaults: leakage and friction on
    s0 = equilibrium_state(p, 0.0)
    out = rk4_rollout(p, s0, np.full(20000, command), 1e-5)
    _, force = hydraulic_derivatives(p, out[:, -1], command, 0.0, 0.0)
    expected = P_S * A_A - P_T * A_B if command > 0 else -(P_S * A_B - P_T * A_A)
    assert float(force) == pytest.approx(expected, rel=1e-3)
    assert p.stall_force_expansion == pytest.approx(P_S * A_A - P_T * A_B, rel=1e-12)


def random_bang_bang(n_steps: int, seed: int) -> np.ndarray:
    """Commands of random sign and level 3-10 V, held 2-20 ms (at 1e-5 s per step)."""
    rng = np.random.default_rng(seed)
    levels = rng.choice([-1.0, 1.0], 300) * rng.uniform(3.0, 10.0, 300)
    return np.repeat(levels, rng.integers(200, 2000, 300))[:n_steps]


@pytest.mark.parametrize("seed", [0, 1])
def test_pressures_stay_within_tank_and_supply(seed: int) -> None:
    p = ServoHydraulicCylinder()
    s0 = np.r_[equilibrium_state(p, 5e3), 0.0, 0.0]
    out = rk4_rollout(p, s0, random_bang_bang(50000, seed), 1e-5, mass=500.0, load=5e3)
    pressures = out[2:4]
    assert np.all(np.isfinite(out))
    assert pressures.min() >= P_T - 1.0 and pressures.max() <= P_S + 1.0
    # The limits were actually reached (without them this run goes ~2 MPa past both).
    assert pressures.min() < P_T + 0.1e6 and pressures.max() > P_S - 0.1e6


@pytest.mark.parametrize("command", [10.0, -10.0])
def test_end_stops_at_full_command_stay_finite(command: float) -> None:
    p = ServoHydraulicCylinder()
    s0 = np.r_[equilibrium_state(p, 0.0), 0.0, 0.0]
    out = rk4_rollout(p, s0, np.full(100000, command), 1e-5, mass=100.0)  # 1 s
    assert np.all(np.isfinite(out))
    x, v = out[4, -1], out[5, -1]
    stall = P_S * A_A - P_T * A_B if command > 0 else P_S * A_B - P_T * A_A
    # At rest in the stop, the spring holds the stall force: penetration = F / k.
    assert abs(x) - 0.25 == pytest.approx(stall / 1e8, rel=2e-2)
    assert np.sign(x) == np.sign(command) and abs(v) < 1e-4
    assert np.max(np.abs(out[4])) < 0.25 + 2e-3


def test_recommended_rk4_step_is_stable_and_accurate() -> None:
    p = ServoHydraulicCylinder()
    hint = stiffness_hint(p, mass=100.0)
    assert 5e-5 <= hint.recommended_step <= hint.rk4_max_step / 2
    # Full command into the end stop, then reversed: the stiffest states of the model.
    commands = np.r_[np.full(60000, 10.0), np.full(60000, -10.0)]
    s0 = np.r_[equilibrium_state(p, 0.0), 0.1, 0.0]
    fine = rk4_rollout(p, s0, commands, 1e-5, mass=100.0)
    k = round(hint.recommended_step / 1e-5)
    coarse = rk4_rollout(p, s0, commands[::k], k * 1e-5, mass=100.0)
    assert np.all(np.isfinite(coarse))
    assert np.max(np.abs(coarse[4] - fine[4, k - 1::k])) < 1e-4            # position, m
    assert np.max(np.abs(coarse[2:4] - fine[2:4, k - 1::k])) < 0.05 * P_S  # pressures


def test_rk4_step_limit_separates_stable_from_unstable() -> None:
    # Textbook RK4 limits: |h lambda| = 2.7853 on the real axis, 2 sqrt(2) on the imaginary.
    assert rk4_max_step(np.array([-1.0])) == pytest.approx(2.785293563, rel=1e-6)
    assert rk4_max_step(np.array([1j, -1j])) == pytest.approx(2 * math.sqrt(2), rel=1e-6)
    assert rk4_max_step(np.array([-2.0, -10.0])) == pytest.approx(0.2785293563, rel=1e-6)
    # On the model: at rest the tanh friction is a damper of slope F_S / v_eps + sigma, so a
    # 20 kg rig has a mode at lambda = -(450 / 2e-3 + 1000) / 20 = -11300 1/s and RK4 needs
    # h < 2.7853 / 11300 = 0.246 ms. A 1 um/s velocity kick decays at 0.9 of that, grows
    # at 1.2 of it.
    p = ServoHydraulicCylinder()
    lam = -(450.0 / 2e-3 + 1000.0) / 20.0
    h_limit = 2.785293563 / abs(lam)
    assert stiffness_hint(p, mass=20.0).max_abs_eigenvalue > 0.98 * abs(lam)
    s0 = np.r_[equilibrium_state(p, 0.0), 0.0, 1e-6]
    for factor, decays in ((0.9, True), (1.2, False)):
        out = rk4_rollout(p, s0, np.full(200, 10.0 * s0[0]), factor * h_limit, mass=20.0)
        assert (abs(out[5, -1]) < 1e-7) == decays, (factor, out[5, -1])


def test_equilibrium_holds_the_load_at_rest() -> None:
    p = ServoHydraulicCylinder()
    loads = np.array([-35e3, -5e3, 0.0, 8e3, 55e3])
    states = equilibrium_state(p, loads)
    assert states.shape == (4, 5)
    assert np.all((states[2:] >= P_T) & (states[2:] <= P_S))
    np.testing.assert_allclose(states[2] * A_A - states[3] * A_B, loads, atol=1e-3)
    rates, force = hydraulic_derivatives(p, states, 10.0 * states[0], np.zeros(5), np.zeros(5))
    np.testing.assert_allclose(force, loads, atol=1e-3)
    assert np.max(np.abs(rates[2:])) < 1.0       # Pa/s, against ~1e10 Pa/s when moving
    # A weighted rig started there stays there.
    s0 = np.r_[equilibrium_state(p, 8e3), 0.0, 0.0]
    out = rk4_rollout(p, s0, np.full(10000, 10.0 * s0[0]), 1e-5, mass=100.0, load=8e3)
    assert np.max(np.abs(out[4])) < 1e-7
    with pytest.raises(ConfigurationError, match=r"load_force\[0\] = 70000.0 N.*allowed range"):
        equilibrium_state(p, 70e3)


def test_friction_hand_values() -> None:
    p = ServoHydraulicCylinder()
    # Far above the Stribeck and smoothing velocities: Coulomb + viscous.
    assert friction_force(p, 0.3) == pytest.approx(300.0 + 1000.0 * 0.3, rel=1e-9)
    assert friction_force(p, -0.3) == pytest.approx(-(300.0 + 1000.0 * 0.3), rel=1e-9)
    assert friction_force(p, 0.0) == 0.0
    # Slope at rest: F_S / v_eps + sigma, finite.
    v = ca.SX.sym("v")
    slope = float(ca.Function("slope", [v], [ca.jacobian(friction_force(p, v), v)])(0.0))
    assert slope == pytest.approx(450.0 / 2e-3 + 1000.0, rel=1e-12)


def test_orifice_derivative_is_finite_at_zero_pressure_drop() -> None:
    p = ServoHydraulicCylinder()
    pa = ca.SX.sym("pa")
    q_a, _ = valve_flows(p, 1.0, pa, P_T)
    dq = ca.Function("dq", [pa], [ca.jacobian(q_a, pa)])
    # At p_A = p_s: -(K_v / sqrt(dp_lam) + G + C_i); the turbulent law alone is infinite.
    expected = -(K_V / math.sqrt(1e5) + 4e-13 + 2e-14)
    assert float(dq(P_S)) == pytest.approx(expected, rel=1e-9)


def test_numpy_and_casadi_evaluations_agree() -> None:
    p = ServoHydraulicCylinder()
    rng = np.random.default_rng(3)
    n = 6
    state = np.vstack([rng.uniform(-1.1, 1.1, n), rng.uniform(-50, 50, n),
                       rng.uniform(P_T, P_S, n), rng.uniform(P_T, P_S, n)])
    u, x, v = rng.uniform(-12, 12, n), rng.uniform(-0.26, 0.26, n), rng.uniform(-0.5, 0.5, n)
    num_rates, num_force = hydraulic_derivatives(p, state, u, x, v)

    sym = [ca.SX.sym(name, *shape) for name, shape in
           (("s", (4, n)), ("u", (n, 1)), ("x", (n, 1)), ("v", (n, 1)))]
    fun = ca.Function("hyd", sym, list(hydraulic_derivatives(p, *sym)))
    sym_rates, sym_force = fun(state, u, x, v)
    np.testing.assert_allclose(np.array(sym_rates), num_rates, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.array(sym_force).ravel(), num_force, rtol=1e-12, atol=1e-9)
    # The flat leg-major layout of a plant state vector gives the same numbers.
    flat_rates, _ = hydraulic_derivatives(p, state.T.ravel(), u, x, v)
    np.testing.assert_allclose(flat_rates, num_rates.T.ravel(), rtol=1e-15)
    # One leg at a time agrees with the vectorised call.
    one_rates, one_force = hydraulic_derivatives(p, state[:, 2], u[2], x[2], v[2])
    np.testing.assert_allclose(one_rates, num_rates[:, 2], rtol=1e-15)
    assert float(one_force) == pytest.approx(num_force[2], rel=1e-15)


def test_nominal_cylinder_is_eq26_with_the_valves_no_load_velocity() -> None:
    """Eq. 26 by default: one K_SV, one C_A, and K_SV U_max / C_A the valve's no-load
    velocity at full opening (0.454 m/s; the old stall-based K_SV gave 33 m/s)."""
    cyl = NominalCylinder()
    assert not cyl.switches and cyl.k_sv_retraction == cyl.k_sv_expansion == cyl.k_sv
    v_full = steady_motion(ServoHydraulicCylinder(), 1.0).velocity
    assert cyl.no_load_velocity(10.0) == pytest.approx(v_full, rel=1e-12)
    assert cyl.no_load_velocity(10.0) == pytest.approx(hand_steady_motion(1.0, 0.0)[0], rel=0.01)
    assert cyl.k_sv == pytest.approx(90.88, abs=0.01)
    u = np.array([4.0, -4.0, 0.0, 25.0])
    direction = np.array([1.0, 0.0, 1.0, 1.0])               # ignored by Eq. 26
    force = nominal_force(cyl, u, np.zeros(4), direction)
    np.testing.assert_allclose(force, cyl.k_sv * np.clip(u, -10, 10), rtol=1e-15)  # saturated at 10 V
    assert nominal_force(cyl, 0.0, 0.1, 1.0) == pytest.approx(-2000.0 * 0.1)
    us, ls, ds = ca.SX.sym("u", 4), ca.SX.sym("l", 4), ca.SX.sym("d", 4)
    fun = ca.Function("nominal", [us, ls, ds], [nominal_force(cyl, us, ls, ds)])
    np.testing.assert_allclose(np.array(fun(u, 0.3 * u, direction)).ravel(),
                               nominal_force(cyl, u, 0.3 * u, direction), rtol=1e-14)


@pytest.mark.parametrize("flow_switching", [False, True])
def test_reversal_keeps_holding_force_and_no_load_speed_continuous(flow_switching) -> None:
    """Through a reversal of the motion at a fixed command (the latch flips at |ldot| = v_h)
    the force changes by (C_A,r - C_A,e) v_h only (< 1 N of a 368 N hold; the K_SV switch
    stepped it by 33 %, 368 -> 248 N), and the no-load velocity K_SV U / C_A(sigma) is
    continuous in the command, its gain switching by the valve's velocity-gain ratio."""
    cyl = NominalCylinder.from_servo(ServoHydraulicCylinder(), flow_switching=flow_switching)
    v_e, v_r = (abs(steady_motion(ServoHydraulicCylinder(), s).velocity) for s in (1.0, -1.0))
    ratio = v_r / v_e if flow_switching else 1.0
    assert cyl.retraction_velocity_ratio == pytest.approx(ratio, rel=1e-12)
    if flow_switching:                                        # 0.81 = sqrt(A_B / A_A) within 2 %
        assert ratio == pytest.approx(math.sqrt(ALPHA), rel=0.02)
    u_hold = 367.6 / cyl.k_sv                                  # gravity per leg (V)
    ld = -np.linspace(0.0, 3.0 * cyl.direction_hysteresis, 301)  # a leg starting to retract
    sigma = np.ones_like(ld)
    for k in range(1, len(ld)):                               # latched sample by sample
        sigma[k] = next_direction(cyl, sigma[k - 1], ld[k])
    force = nominal_force(cyl, np.full_like(ld, u_hold), ld, sigma)
    assert force[0] == pytest.approx(367.6, rel=1e-12)
    assert nominal_force(cyl, u_hold, 0.0, 0.0) == nominal_force(cyl, u_hold, 0.0, 1.0)
    jump = np.max(np.abs(np.diff(force)))
    smooth = cyl.c_a_retraction * np.max(np.abs(np.diff(ld)))  # the damping term alone
    step = (cyl.c_a_retraction - cyl.c_a_expansion) * cyl.direction_hysteresis
    assert jump <= smooth + step + 1e-9 and step < 1.0
    assert sigma[-1] == 0.0                                  # the latch did flip
    small = 1e-6
    assert cyl.no_load_velocity(small, 1.0) == pytest.approx(cyl.k_sv * small / cyl.c_a, rel=1e-12)
    assert cyl.no_load_velocity(-small, 0.0) == pytest.approx(-ratio * cyl.no_load_velocity(small, 1.0),
                                                              rel=1e-12)
    assert cyl.no_load_velocity(-10.0, 0.0) == pytest.approx(-(v_r if flow_switching else v_e), rel=1e-12)


def test_direction_latch_has_hysteresis() -> None:
    cyl = NominalCylinder()                                   # v_h = 2 mm/s
    v = np.array([0.0025, -0.0025, 0.0015, -0.0015, 0.0])
    np.testing.assert_array_equal(next_direction(cyl, np.zeros(5), v), [1, 0, 0, 0, 0])
    np.testing.assert_array_equal(next_direction(cyl, np.ones(5), v), [1, 0, 1, 1, 1])
    d, vs = ca.SX.sym("d", 5), ca.SX.sym("v", 5)
    fun = ca.Function("latch", [d, vs], [next_direction(cyl, d, vs)])
    np.testing.assert_array_equal(np.array(fun(np.ones(5), v)).ravel(), [1, 0, 1, 1, 1])
    with pytest.raises(ConfigurationError, match="k_sv"):
        NominalCylinder(k_sv=0.0)
    with pytest.raises(ConfigurationError, match="retraction_velocity_ratio"):
        NominalCylinder(retraction_velocity_ratio=-0.8)


def test_nominal_cylinder_matched_to_the_servo_model() -> None:
    stall = NominalCylinder.from_servo(ServoHydraulicCylinder(supply_pressure=14e6), basis="stall")
    assert stall.k_sv == pytest.approx(14e6 * A_A / 10.0, rel=1e-12)
    # Velocity basis: K_SV * 10 V / C_A(sigma) equals the hand no-load velocity at full opening.
    fast = NominalCylinder.from_servo(IDEAL, c_a=2000.0, flow_switching=True)
    assert fast.k_sv * 10.0 / fast.c_a_expansion == pytest.approx(hand_steady_motion(1.0, 0.0)[0], rel=1e-3)
    assert fast.k_sv * 10.0 / fast.c_a_retraction == pytest.approx(
        -hand_steady_motion(-1.0, 0.0)[0], rel=1e-3)
    with pytest.raises(ConfigurationError, match="basis = 'flow'"):
        NominalCylinder.from_servo(IDEAL, basis="flow")


def test_toml_round_trip(tmp_path) -> None:
    changed = ServoHydraulicCylinder(supply_pressure=14e6, bulk_modulus=1.0e9, stroke=0.4,
                                     coulomb_friction=0.0)
    path = tmp_path / "cyl.toml"
    changed.to_toml(path)
    assert ServoHydraulicCylinder.from_toml(path) == changed
    changed.to_toml(path, table="plant.hydraulics")
    assert ServoHydraulicCylinder.from_toml(path, table="plant.hydraulics") == changed
    partial = tmp_path / "partial.toml"
    partial.write_text("[hydraulics]\nsupply_pressure = 14000000\n")
    loaded = ServoHydraulicCylinder.from_toml(partial)
    assert loaded.supply_pressure == 14e6 and loaded.bore_diameter == 0.063


@pytest.mark.parametrize("body, pattern", [
    ("bore_dia = 0.063", r"unknown field\(s\) \['bore_dia'\].*allowed fields"),
    ("bore_diameter = 0.0", r"'bore_diameter' = 0.0 is out of range.*\(0, 1\] m"),
    ("supply_pressure = -21e6", r"'supply_pressure' = -21000000.0 is out.*\(1e\+06, 4e\+07\] Pa"),
    ("bore_diameter = 63", r"'bore_diameter' = 63.0 is out of range"),
    ("bulk_modulus = '1.2e9'", r"'bulk_modulus' = '1.2e9' has type str"),
    ("stroke = true", r"'stroke' = True has type bool"),
    ("valve_damping = nan", r"'valve_damping' = nan is out of range"),
    ("rod_diameter = 0.07", r"'rod_diameter' = 0.07 is not allowed.*< bore_diameter"),
])
def test_toml_bad_input_names_file_field_value_and_range(tmp_path, body: str,
                                                         pattern: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(f"[hydraulics]\n{body}\n")
    with pytest.raises(ConfigurationError, match=pattern) as err:
        ServoHydraulicCylinder.from_toml(path)
    assert str(path) in str(err.value)


def test_toml_missing_table_and_broken_file(tmp_path) -> None:
    path = tmp_path / "other.toml"
    path.write_text("[plant]\nrate = 1000\n")
    with pytest.raises(ConfigurationError, match=r"missing table \[hydraulics\]"):
        ServoHydraulicCylinder.from_toml(path)
    path.write_text("[hydraulics\nstroke = 0.5\n")
    with pytest.raises(ConfigurationError, match="invalid TOML"):
        ServoHydraulicCylinder.from_toml(path)


def test_equilibria_of_many_loads_agree_with_the_bracketed_search(monkeypatch) -> None:
    """equilibrium_state solves all loads at once by Newton's method; the per-load bracketed
    search (its fallback, forced here) gives the same states."""
    from stewart_dyn.hydraulics import operating
    p = ServoHydraulicCylinder()
    loads = np.linspace(-34e3, 54e3, 23)
    at_once = equilibrium_state(p, loads)
    _, solved = operating._newton_equilibria(p, loads, at_once[[0, 2, 3], 0])
    assert solved.all()
    monkeypatch.setattr(operating, "_newton_equilibria",
                        lambda params, targets, start: (np.zeros((3, len(targets))), np.zeros(len(targets), bool)))
    one_by_one = equilibrium_state(p, loads)
    np.testing.assert_allclose(at_once[0], one_by_one[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(at_once[2:], one_by_one[2:], rtol=1e-12)
