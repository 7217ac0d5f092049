"""Eq. 24 and the split of Eq. 25 against the Pinocchio model and first-order analysis."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from stewart_dyn.hydraulics import NominalCylinder, ServoHydraulicCylinder
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics
from stewart_dyn.model.split import format_table, linear_split
from stewart_dyn.model.symbolic import build_symbolic_model


@pytest.fixture(scope="module")
def sym(platform):
    return build_symbolic_model(platform)


@pytest.fixture(scope="module")
def split(platform, sym):
    return linear_split(platform, sym, NominalCylinder())


@pytest.mark.parametrize("flow_switching", [False, True])
def test_split_reproduces_eq24(platform, sym, flow_switching):
    """Plant accelerations satisfy Pinocchio's Eq. 22 + Eq. 23 (an independent formulation)
    with the direction's C_A, at home, at rest and moving out or in, and the split's
    M_TL ldd + C_TL ld + F = K_SV U_A (Eq. 25): exactly for Eq. 26 (the default); for the
    flow-switched cylinder in Table 1's convention, whose retraction row is the plant's
    times r with the inertia term M_TL ldd instead of r M_TL ldd (split module docstring)."""
    cyl = NominalCylinder.from_servo(ServoHydraulicCylinder(), flow_switching=flow_switching)
    split = linear_split(platform, sym, cyl)
    config = PlantConfig.simulation(cylinder=cyl)
    f = continuous_dynamics(sym, platform, config)
    home = platform.home_pose
    J = platform.jacobian(home)
    for ld_all, col in ((0.0, 0), (0.05, 0), (-0.05, 1), (0.0, 1)):
        qd = np.linalg.solve(J, np.full(6, ld_all))
        c_a = cyl.c_a_expansion if col == 0 else cyl.c_a_retraction
        for u in (np.full(6, 0.4), np.array([0.1, 0.9, 0.3, 0.5, 0.2, 0.7]), np.array([-0.2, 0.4, -0.5, 0.1, 0.3, -0.1])):
            latch = np.full(config.n_cylinder_states, 1.0 - col)   # 1 expansion, 0 retraction
            qdd = np.asarray(f(np.concatenate([home, qd, latch]), u)[0]).ravel()[6:12]
            ldd = J @ qdd + platform.jacobian_dot_times_qd(home, qd)
            ld = J @ qd
            r = cyl.retraction_velocity_ratio if col == 1 else 1.0
            m_tl = split.nominal.m_tl[:, col]
            lhs = (m_tl * ldd + split.nominal.c_tl[:, col] * ld
                   + r * np.asarray(split.F(home, qd, ldd)).ravel() + (r - 1.0) * m_tl * ldd)
            np.testing.assert_allclose(lhs, split.nominal.k_sv[:, col] * u, rtol=1e-8, atol=1e-6)
            Mt, Ct, Gt = platform.leg_space_dynamics(home, qd)
            np.testing.assert_allclose((Mt + cyl.m_a * np.eye(6)) @ ldd + (Ct + c_a * np.eye(6)) @ ld + Gt,
                                       cyl.k_sv * u, rtol=1e-8, atol=1e-6)


def test_F_vanishes_to_first_order_apart_from_gravity(platform):
    plat = dataclasses.replace(platform, model=pin.Model(platform.model))
    plat.model.gravity.linear[:] = 0.0
    sp = linear_split(plat, build_symbolic_model(plat), NominalCylinder())
    home, zero, eps = plat.home_pose, np.zeros(6), 1e-6
    F = lambda q, qd, ldd: np.asarray(sp.F(q, qd, ldd)).ravel()  # noqa: E731
    np.testing.assert_allclose(F(home, zero, zero), 0.0, atol=1e-12)
    for k in range(6):
        e = np.eye(6)[k] * eps
        dq = (F(home + e, zero, zero) - F(home - e, zero, zero)) / (2 * eps)
        dqd = (F(home, e, zero) - F(home, -e, zero)) / (2 * eps)
        assert np.abs(dq).max() < 1e-6 and np.abs(dqd).max() < 1e-6
    dldd = np.column_stack([(F(home, zero, e) - F(home, zero, -e)) / (2 * eps) for e in np.eye(6) * eps])
    np.testing.assert_allclose(np.diag(dldd), 0.0, atol=1e-6)   # decoupled part is all in M_TL
    np.testing.assert_allclose(dldd, sp.coupling_inertia, atol=1e-6)
    assert np.abs(sp.coupling_inertia).max() > 10.0              # ...and the coupling is real


def test_gravity_is_the_zeroth_order_term(platform, split):
    home, zero = platform.home_pose, np.zeros(6)
    _, _, Gt = platform.leg_space_dynamics(home, zero)
    np.testing.assert_allclose(np.asarray(split.F(home, zero, zero)).ravel(), Gt, rtol=1e-10)


def test_friction_enters_F(platform, sym):
    hyd = ServoHydraulicCylinder()
    with_friction = linear_split(platform, sym, NominalCylinder(), hyd)
    home = platform.home_pose
    qd = np.linalg.solve(platform.jacobian(home), np.full(6, 0.05))  # all legs at +5 cm/s
    base = linear_split(platform, sym, NominalCylinder())
    diff = np.asarray(with_friction.F(home, qd, np.zeros(6)) - base.F(home, qd, np.zeros(6))).ravel()
    from stewart_dyn.hydraulics import friction_force
    np.testing.assert_allclose(diff, friction_force(hyd, 0.05), rtol=1e-12)


def test_table1_like_values(platform, sym, split):
    rows = split.table()
    omega = np.array([[r["omega_n"] for r in rows if r["direction"] == d] for d in ("expansion", "retraction")])
    zeta = np.array([[r["zeta"] for r in rows if r["direction"] == d] for d in ("expansion", "retraction")])
    assert np.all((omega[0] > 15.0) & (omega[0] < 16.5))     # paper: 15.0-16.0 rad/s
    assert np.all((zeta[0] > 0.65) & (zeta[0] < 0.75))       # paper: 0.7
    np.testing.assert_allclose(omega[1], omega[0], rtol=1e-12)   # Eq. 26: one model per leg
    np.testing.assert_allclose(zeta[1], zeta[0], rtol=1e-12)
    # The flow-switched cylinder in Table 1's convention: omega_n^2 scales with the velocity gain.
    cyl = NominalCylinder.from_servo(ServoHydraulicCylinder(), flow_switching=True)
    sw = linear_split(platform, sym, cyl).table()
    w_r = np.array([r["omega_n"] for r in sw if r["direction"] == "retraction"])
    np.testing.assert_allclose((w_r / omega[0]) ** 2, cyl.retraction_velocity_ratio, rtol=1e-12)
    text = format_table(rows)
    assert text.count("expansion") == 6 and "M_TL (kg), C_TL (N s/m)" in text
