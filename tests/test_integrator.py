"""The plant integrators (stewart_dyn.sim.integrators, stewart_dyn.sim.plant.rk4_step) against
closed-form solutions: the order of each method, the force of the first stage, unrolled
steps."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from stewart_dyn.sim.integrators import ORDER, rk_step
from stewart_dyn.sim.plant import rk4_step

#: A damped oscillator and a decaying mode, xdot = A x + B u; "U_P" = C x + u.
A = np.array([[0.0, 1.0, 0.0], [-400.0, -4.0, 0.0], [0.0, 0.0, -30.0]])
B = np.array([[0.0], [1.0], [2.0]])


def linear_system() -> ca.Function:
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 1)
    return ca.Function("lin", [x, u], [ca.DM(A) @ x + ca.DM(B) @ u, x[0] + u], ["x", "u"], ["xdot", "U_P"])


def exact(x0: np.ndarray, u: float, t: float) -> np.ndarray:
    """Zero-order-hold solution from the augmented matrix exponential."""
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3:] = A, B
    return (expm(aug * t) @ np.append(x0, u))[:3]


def test_rk4_is_fourth_order_and_reports_the_initial_force():
    f, x0, u, t = linear_system(), np.array([0.01, -0.2, 0.5]), 3.0, 0.02
    errors = []
    for steps in (4, 8, 16):
        x_next, force = rk4_step(f, t / steps, steps)(x0, u)
        errors.append(np.abs(np.asarray(x_next).ravel() - exact(x0, u, t)).max())
        assert float(force) == pytest.approx(x0[0] + u, rel=1e-15)
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((rates > 3.8) & (rates < 4.3)), rates


def test_folded_steps_equal_repeated_single_steps():
    f, x0, u = linear_system(), np.array([0.01, -0.2, 0.5]), -1.5
    one = rk4_step(f, 1e-3)
    x = x0
    for _ in range(7):
        x = one(x, u)[0]
    np.testing.assert_allclose(np.asarray(rk4_step(f, 1e-3, 7)(x0, u)[0]), np.asarray(x),
                               rtol=1e-14, atol=1e-16)


@pytest.mark.parametrize("method", sorted(ORDER))
def test_each_method_converges_at_its_order(method):
    f, x0, u, t = linear_system(), np.array([0.01, -0.2, 0.5]), 3.0, 0.1
    steps = (8, 16, 32)
    errors = [np.abs(np.asarray(rk_step(f, t / n, n, method)(x0, u)[0]).ravel() - exact(x0, u, t)).max()
              for n in steps]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - ORDER[method]) < 0.4), rates


def test_rk6_has_order_six_on_a_nonlinear_system():
    """Van der Pol: the nonlinear order conditions, beyond the linear ones."""
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    f = ca.Function("vdp", [x, u], [ca.vertcat(x[1], 2 * (1 - x[0] ** 2) * x[1] - x[0] + u), x[0]])
    x0 = np.array([2.0, 0.0])
    fine = np.asarray(rk_step(f, 1 / 2000, 2000, "rk6")(x0, 0.1)[0]).ravel()
    errors = [np.abs(np.asarray(rk_step(f, 1 / n, n, "rk6")(x0, 0.1)[0]).ravel() - fine).max()
              for n in (20, 40, 80)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 5.5), rates
