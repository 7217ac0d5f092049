"""Valve land overlap (dead band), main-stage slew limit and the inverse dead band (issue 21).

References are built here: the orifice law by hand, a forward-Euler spool integration, the
dead band's definition, and a second formulation of the drawn plant's overlap."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.control import build_controller, gains_from_lambda
from stewart_dyn.control.deadband import LINEAR_ZONE_V, dead_band, inverse_dead_band, valve_deadband_v
from stewart_dyn.hydraulics import (ServoHydraulicCylinder, equilibrium_state, hydraulic_derivatives,
                                    steady_motion, valve_flows)
from stewart_dyn.hydraulics.valves import proportional_valve, servo_valve
from stewart_dyn.model.nominal import NominalModel
from stewart_dyn.sim.drawn_parameters import nominal_parameters, parameter_index, spread_hydraulics
from stewart_dyn.studies.robustness.spread import PlantSpread

#: An orifice-only valve (no leakage) with 5 % lap: inside the lap no flow at all.
LAPPED = ServoHydraulicCylinder(valve_overlap=0.05, valve_leakage=0.0, internal_leakage=0.0)


def hand_land(params: ServoHydraulicCylinder, opening: np.ndarray, dp: float) -> np.ndarray:
    """One land's orifice flow (m^3/s) with the laminar regularisation, by hand."""
    return (params.orifice_coefficient * opening * dp / (dp**2 + params.laminar_pressure**2) ** 0.25
            + params.valve_leakage * dp)


def test_flow_is_zero_inside_the_overlap_and_continuous_outside():
    p_a, p_b = 8e6, 12e6
    inside = np.linspace(-0.05, 0.05, 11)
    q_a, q_b = valve_flows(LAPPED, inside, p_a, p_b)
    np.testing.assert_array_equal(q_a, 0.0)
    np.testing.assert_array_equal(q_b, 0.0)
    # outside: the orifice law at the opening beyond the lap, rescaled to full opening at 1
    xv = np.array([0.06, 0.3, 1.0, -0.06, -0.3, -1.0])
    a = (np.abs(xv) - 0.05) / 0.95
    q_a, q_b = valve_flows(LAPPED, xv, p_a, p_b)
    ps, pt = LAPPED.supply_pressure, LAPPED.tank_pressure
    expected_a = np.where(xv > 0, hand_land(LAPPED, a, ps - p_a), -hand_land(LAPPED, a, p_a - pt))
    expected_b = np.where(xv > 0, -hand_land(LAPPED, a, p_b - pt), hand_land(LAPPED, a, ps - p_b))
    np.testing.assert_allclose(q_a, expected_a, rtol=1e-12)
    np.testing.assert_allclose(q_b, expected_b, rtol=1e-12)
    # continuous at the edges of the band: the flow grows linearly from 0 there
    for edge in (0.05, -0.05):
        eps = np.array([1e-9, 1e-6]) * np.sign(edge)
        q = valve_flows(LAPPED, edge + eps, p_a, p_b)[0]
        assert abs(q[0]) < 1e-9 * abs(q[1]) / 1e-6 * 1.01 + 1e-18
        assert q[1] / q[0] == pytest.approx(1e3, rel=1e-6)
    # the rated flow at full opening is unchanged by the lap: same no-load velocity
    zero_lap = dataclasses.replace(LAPPED, valve_overlap=0.0)
    np.testing.assert_allclose(valve_flows(LAPPED, 1.0, p_a, p_b), valve_flows(zero_lap, 1.0, p_a, p_b),
                               rtol=1e-15)


def test_lapped_valve_still_has_equilibria_and_steady_motion():
    """The land leakage keeps the pressures at rest defined: the equilibrium that holds a
    load sits just outside the lap and is a rest point of the derivatives."""
    valve = proportional_valve()
    loads = np.array([0.0, 367.6, -500.0])
    states = equilibrium_state(valve, loads)
    assert np.all(np.abs(states[0]) > valve.valve_overlap)
    rates, force = hydraulic_derivatives(valve, states, states[0] * valve.command_max, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(force, loads, atol=1e-6)
    assert np.max(np.abs(rates[2:])) < 1e-3            # Pa/s, against 1e9 Pa/s scales
    assert steady_motion(valve, 1.0).velocity == pytest.approx(0.4544, rel=1e-3)


def test_slew_limit_bounds_the_spool_rate():
    """A full -1 -> +1 command step: the spool rate never exceeds the limit, the stroke
    takes at least 2/s; without the limit (servo valve) the same spool is faster."""
    slow = servo_valve(valve_slew_rate=50.0)
    h, n = 1e-5, 6000
    state = np.array([-1.0, 0.0, 10e6, 10e6])
    fast_state = state.copy()
    xs, rates, fast = [], [], []
    for _ in range(n):                               # forward Euler at 10 us, by hand
        d, _ = hydraulic_derivatives(slow, state, 10.0, 0.0, 0.0)
        state = state + h * d
        xs.append(state[0])
        rates.append(d[0])
        d_f, _ = hydraulic_derivatives(servo_valve(), fast_state, 10.0, 0.0, 0.0)
        fast_state = fast_state + h * d_f
        fast.append(d_f[0])
    rates = np.array(rates)
    assert np.max(np.abs(rates)) <= 50.0 + 1e-12
    assert np.max(rates) == pytest.approx(50.0)                  # the limit is reached
    reach = np.argmax(np.array(xs) > 0.99) * h
    assert reach >= 1.99 / 50.0                                  # 2 strokes at 50 1/s
    assert np.max(fast) > 200.0                                   # 460 1/s unlimited


def test_slew_limit_does_not_change_an_unlimited_spool_bit_for_bit():
    s = np.array([[0.1, -0.3], [5.0, -20.0], [9e6, 11e6], [12e6, 8e6]])
    a = hydraulic_derivatives(servo_valve(), s, np.array([2.0, -4.0]), np.zeros(2), np.zeros(2))
    b = hydraulic_derivatives(servo_valve(valve_slew_rate=1e6), s, np.array([2.0, -4.0]),
                              np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(a[0], b[0])


def test_inverse_dead_band_composed_with_the_dead_band_is_the_identity_outside_the_zone():
    u_db, u_max = 0.3, 10.0
    u = np.concatenate([np.linspace(-9.7, -LINEAR_ZONE_V, 200), np.linspace(LINEAR_ZONE_V, 9.7, 200)])
    np.testing.assert_allclose(dead_band(inverse_dead_band(u, u_db, u_max), u_db), u, rtol=0, atol=1e-14)
    # inside the zone: continuous, odd, linear through zero, and saturated at u_max outside
    small = np.linspace(-LINEAR_ZONE_V, LINEAR_ZONE_V, 41)
    v = inverse_dead_band(small, u_db, u_max)
    np.testing.assert_allclose(v, small * (LINEAR_ZONE_V + u_db) / LINEAR_ZONE_V, rtol=1e-14)
    assert inverse_dead_band(LINEAR_ZONE_V, u_db, u_max) == pytest.approx(LINEAR_ZONE_V + u_db)
    assert inverse_dead_band(9.9, u_db, u_max) == u_max and inverse_dead_band(-9.9, u_db, u_max) == -u_max
    # no dead band: the command unchanged, bit for bit; CasADi gives the numpy numbers
    np.testing.assert_array_equal(inverse_dead_band(u, 0.0, u_max), u)
    us = ca.SX.sym("u", 5)
    f = ca.Function("idb", [us], [inverse_dead_band(us, u_db, u_max)])
    probe = np.array([-3.0, -0.05, 0.0, 0.02, 7.0])
    np.testing.assert_allclose(np.array(f(probe)).ravel(), inverse_dead_band(probe, u_db, u_max), rtol=1e-15)


def test_controllers_compensate_the_valve_dead_band():
    """Gains.with_valve_deadband sets u_db = overlap x U_max (0.3 V for the proportional rig);
    the controller's command is then the inverse dead band of the uncompensated one, and the
    observer state (driven by the realised input) is the same."""
    nominal = NominalModel.uniform(90.0, 2000.0, 90.9, 73.8)
    gains = gains_from_lambda(20.0, eps_o=0.0135, eps_s=0.27, beta=1.0, nominal=nominal)
    comp = gains.with_valve_deadband(proportional_valve())
    assert comp.deadband_v == pytest.approx(0.3) == valve_deadband_v(proportional_valve())
    assert gains.with_valve_deadband(servo_valve()).deadband_v == 0.0
    for kind in ("smc", "smcspo"):
        plain, lapped = build_controller(kind, gains), build_controller(kind, comp)
        y = np.full(6, 1.2) + np.array([1e-3, -2e-3, 5e-4, 0.0, -1e-4, 3e-3])
        r = np.concatenate([np.full(6, 1.2), np.linspace(-0.05, 0.05, 6), np.zeros(6), np.full(6, 367.0)])
        x0 = plain.initial_state(np.full(6, 1.2), r)
        xa, ua, _ = plain.simulate_step(x0, y, r)
        xb, ub, _ = lapped.simulate_step(x0, y, r)
        np.testing.assert_allclose(ub, inverse_dead_band(ua, 0.3, 10.0), rtol=1e-14)
        np.testing.assert_array_equal(xa, xb)
        assert np.any(np.abs(ua) >= LINEAR_ZONE_V)        # the compensation acted


def test_monte_carlo_draws_the_overlap_per_leg(platform):
    """Per-leg lap deviations within the stated +-1 %, in the parameter block; the drawn
    plant's flows equal those of a valve with that lap (a second formulation)."""
    spread = PlantSpread.from_toml()
    tol = spread.tolerance("leg", "overlap")
    assert (tol.low, tol.high, tol.unit) == (-0.01, 0.01, "-") and tol.source
    valve = proportional_valve()
    plants = spread.draw(20, 7, hydraulics=valve, platform=platform)
    drawn = plants.drawn["leg.overlap"]
    assert drawn.shape == (20, 6) and np.all(np.abs(drawn) <= 0.01) and np.std(drawn) > 0.003
    np.testing.assert_array_equal(plants.parameters[:, parameter_index("overlap")], drawn)
    assert np.all(spread.without_spread().draw(2, 7, hydraulics=valve, platform=platform)
                  .parameters[:, parameter_index("overlap")] == 0.0)
    par = nominal_parameters(valve, np.zeros(3))
    par[parameter_index("overlap")] = drawn[0]
    xv = np.array([0.025, 0.035, 0.045, -0.03, 0.2, -0.6])
    state = np.column_stack([xv, np.zeros(6), np.full(6, 8e6), np.full(6, 12e6)]).reshape(-1)
    zdot = np.array(spread_hydraulics(valve, ca.DM(state), ca.DM.zeros(6), ca.DM.zeros(6), ca.DM.zeros(6),
                                      ca.DM(par))[0]).reshape(6, 4)
    for j in range(6):
        leg = dataclasses.replace(valve, valve_overlap=valve.valve_overlap + drawn[0, j])
        d, _ = hydraulic_derivatives(leg, state.reshape(6, 4)[j], 0.0, 0.0, 0.0)
        np.testing.assert_allclose(zdot[j, 2:], d[2:], rtol=1e-12)


def test_evaluation_run_compensates_the_experiment_valve(platform):
    """The evaluation compensates the experiment valve's dead band by default: the run's gains
    carry the valve's 0.3 V, those of Run(deadband_compensation=False) none, and the
    compensation changes the commands (both runs finish); the simulation plant has none."""
    from stewart_dyn.scenario.loader import load_scenario
    from stewart_dyn.studies.evaluation import Run, evaluate_plant
    from stewart_dyn.sim.plant import PlantConfig
    from stewart_dyn.model.split import linear_split
    from stewart_dyn.model.symbolic import build_symbolic_model
    from stewart_dyn.model.trajectory import paper_roll_translation
    config = PlantConfig.for_evaluation("experiment")
    nominal = linear_split(platform, build_symbolic_model(platform), config.equivalent_cylinder).nominal
    ref = paper_roll_translation(platform, duration=0.5, hold=0.3)
    runs = {"plain": Run("smcspo", deadband_compensation=False), "compensated": Run("smcspo")}
    ev = evaluate_plant(platform, config, nominal, load_scenario().design, ref, runs=runs, progress=lambda s: None)
    assert ev.gains["plain"].deadband_v == 0.0
    assert ev.gains["compensated"].deadband_v == pytest.approx(0.3)
    assert [ev.results[k].status_text()[0] for k in runs] == ["ok", "ok"]
    assert np.abs(ev.results["compensated"].u - ev.results["plain"].u).max() > 0.1
    assert PlantConfig.for_evaluation("simulation").command_dead_band == 0.0
