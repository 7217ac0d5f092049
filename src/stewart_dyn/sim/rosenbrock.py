r"""A linearly implicit (Rosenbrock) step of the experiment plant's held model.

The valve-driven plant is stiff in two places that an explicit step must resolve: the seal
friction at rest, :math:`\partial F_f/\partial v = F_S/v_\epsilon + \sigma` = 2.3e5 N s/m on
a leg-space mass of about 42 kg (an eigenvalue about -5.4e3 1/s of the leg velocities, linearised
at recorded states, ``benchmarks/step_bound.py``), and
the orifice-chamber pole of a stalled cylinder (about -1.4e4 1/s,
:func:`stewart_dyn.hydraulics.stiffness_hint`); RK4 needs 0.2 ms for them. Both live in the
cylinder block and the leg velocities, which a linearly implicit step takes implicitly at
the cost of small linear solves.

On the held model of :mod:`stewart_dyn.sim.multirate` (terms :math:`P, b, J, l_0` held over
the step, :math:`x = [q, \dot q, z, \pi]` with the cylinder states :math:`z` and a drawn
plant's constant parameters :math:`\pi`),

.. math::

    \dot q = \dot q,\quad \ddot q = P\,F(z, l, v) - b,\quad \dot z = G(z, u, l, v),
    \qquad l = l_0 + Jq,\ v = J\dot q,

a step of size :math:`h` of a Rosenbrock method (:data:`TABLEAUX`; ROS2: J. G. Verwer,
E. J. Spee, J. G. Blom, W. Hundsdorfer, SIAM J. Sci. Comput. 20, 1999,
:math:`\gamma = 1 + 1/\sqrt2`),

.. math::

    W k_1 = f(x),\qquad W k_2 = f(x + h k_1) - 2k_1,\qquad
    x^+ = x + \tfrac32 h k_1 + \tfrac12 h k_2,\qquad W = I - \gamma h A,

with :math:`A` the Jacobian of the held model at :math:`x` except the columns of
:math:`\pi` (a drawn plant's clock: its pulse and payload step) and, of
:math:`\partial G/\partial z`, the couplings between legs (a drawn plant's shared pump):
exact on the nominal plant, which the non-W methods ``"rodas3"``, ``"ros4"`` need; ROS2 is a
W-method, second order for any :math:`A`. With
:math:`G_z, G_v, G_l = \partial G/\partial (z, v, l)` and
:math:`F_z, F_v, F_l = \partial F/\partial (z, v, l)` (per leg; :math:`F_v` the friction
and end-stop damping slope, :math:`F_l` the end-stop stiffness, diagonal), :math:`W k = r`
is solved by eliminating the cylinder block first (:math:`l_r = J r_q`):

.. math::

    Y_v = W_z^{-1}(G_v + \gamma h G_l),\quad Y_r = W_z^{-1}(r_z + \gamma h G_l l_r),\quad
    W_z = I - \gamma h G_z,\quad S = F_v + \gamma h F_l + \gamma h F_z Y_v\ (\text{diagonal}),

    (I - \gamma h P S J)\,k_{\dot q} = r_{\dot q} + \gamma h P (F_z Y_r + F_l l_r),\quad
    k_z = Y_r + \gamma h Y_v J k_{\dot q},\quad k_q = r_q + \gamma h k_{\dot q},\quad
    k_\pi = r_\pi

(six 2x2 spool and six 2x2 chamber blocks, one 6x6 system). The factorizations of later
stages are those of the first (common subexpressions of the generated code).
``tests/test_rosenbrock.py`` checks the solve against a dense one and the second order over
one step and over a controller period.

Measured (8 PD runs of 10 s of ``benchmarks/plant_speed.py``, leg lengths at the 100 Hz
instants, worst leg and run): it does **not** keep the 5 um guard, so it is not the default
(:attr:`~stewart_dyn.sim.plant_config.PlantConfig.hydraulic_step` ``"rk4"``). Against the
single-rate plant at 0.05 ms ROS2 deviates 56 um at 1 ms, 32 um at 0.5 ms, 55 um at 0.2 ms;
``"rodas3"`` 60 um at 1 ms, 58 um at 0.5 ms; ``"ros4"`` 55 um at 1 ms, 29 um at 0.5 ms.
Against the explicit held plant at 0.05 ms (the same held model, so only the step
differs; RK4 at 0.2 ms: 0.40 um): ROS2 61 um at 0.1 ms, 61 um at 0.05 ms, 22 um at
0.025 ms (per run 0.4-22 um). This is not a model discrepancy: the right-hand side is the
explicit plant's function, the matrix :math:`A` is its exact Jacobian (to 4e-16 relative,
against ``ca.jacobian`` of :func:`~stewart_dyn.sim.multirate.held_dynamics`), and ROS2
converges to the explicit plant with its second order, on a whole controller period with
the held terms refreshed and the computation delay's two commands
(``tests/test_rosenbrock.py``: 3.5-4.0x per halving) and on a closed-loop run (one PD run
of 2 s: 24 um at 1 ms, 21 um at 0.5 ms, 34 um at 0.2 ms, then 20.8, 5.4, 1.4 um at 0.1,
0.05, 0.025 ms, 3.8-3.9x per halving; RK4 at 0.1 ms: 4.3 nm). Why the 10 s deviation
saturates near 60 um: on these P-loop runs legs keep oscillating about their smooth path by
up to 31-45 um peak (the converged explicit plant, the worst run, about a cubic fit over
three 0.4 s windows; rms rate over rms length 240-770 rad/s, the oil column's range, an
estimate from the 100 Hz samples), and the phase of a sustained oscillation is not restored
(ROS2's deviation there is, to 75-98 % of its variance in five of six windows, the
oscillation shifted by 0.1-1.2 ms; the sixth is out of phase), so a step's phase error
accumulates over the run until the two solutions are out of phase: about twice the amplitude, whatever
the step, until the accumulated phase error is small (ROS2: below 0.025 ms; RK4's error
constant is about 5000x smaller at 0.1 ms). One 1 ms step from a PD-run state (leg rates
0.9-15 mm/s) deviates from RK4 at 1/64 ms by 0.4 nm-0.3 um with ROS2 at 1 ms, by 0.1-22 pm
with RK4 at 0.2 ms; a linearly implicit step would need a far smaller phase error at 1 ms
(e.g. a higher order in the oil column, about 540 rad/s) to keep the guard.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import casadi as ca
import numpy as np

from .multirate import N_HELD, held_cylinders

#: :math:`\gamma` of ROS2 (L-stable).
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
#: Rosenbrock methods in the form :math:`(\tfrac{1}{\gamma h} I - A)K_i = f(x + \sum_{j<i}
#: a_{ij}K_j) + \sum_{j<i}\tfrac{c_{ij}}{h}K_j`, :math:`x^+ = x + \sum_i m_i K_i`:
#: ``(gamma, a rows, c rows, m, new f per stage)`` (coefficients as in KPP's rosenbrock
#: integrator: A. Sandu et al., Atmos. Environ. 31, 1997). ``"ros2"``: order 2, a W-method
#: (any A); ``"rodas3"``: order 3, stiffly accurate, 4 stages and 3 evaluations of f.
TABLEAUX: dict[str, tuple[float, list[list[float]], list[list[float]], list[float], list[bool]]] = {
    "ros2": (GAMMA, [[], [1.0 / GAMMA]], [[], [-2.0 / GAMMA]], [1.5 / GAMMA, 0.5 / GAMMA], [True, True]),
    "ros4": (0.572816062482135, [[], [2.0], [1.867943637803922, 0.2344449711399156],
                                 [1.867943637803922, 0.2344449711399156, 0.0]],
             [[], [-7.137615036412310], [2.580708087951457, 0.6515950076447975],
              [-2.137148994382534, -0.3214669691237626, -0.6949742501781779]],
             [2.255570073418735, 0.2870493262186792, 0.4353179431840180, 1.093502252409163],
             [True, True, True, False]),
    "rodas3": (0.5, [[], [0.0], [2.0, 0.0], [2.0, 0.0, 1.0]], [[], [4.0], [1.0, -1.0], [1.0, -1.0, -8.0 / 3.0]],
               [2.0, 0.0, 1.0, 1.0], [True, False, True, True]),
}


def _leg_blocks(n_legs: int, rows: int) -> ca.Sparsity:
    """The block-diagonal pattern of ``n_legs`` dense ``rows x rows`` blocks."""
    return ca.diagcat(*[ca.DM.ones(rows, rows)] * n_legs).sparsity()


def _solve2(W, r):
    """``W^{-1} r`` for a 2x2 ``W`` (Cramer's rule; any number of columns of ``r``)."""
    det = W[0, 0] * W[1, 1] - W[0, 1] * W[1, 0]
    return ca.vertcat(W[1, 1] * r[0, :] - W[0, 1] * r[1, :], W[0, 0] * r[1, :] - W[1, 0] * r[0, :]) / det


def _leg_solve(Wz, r):
    r"""``Wz^{-1} r`` for the block-diagonal cylinder matrix: per leg the spool block
    :math:`W_{ss}` (the spool does not see the pressures), then the chambers,
    :math:`y_p = W_{pp}^{-1}(r_p - W_{ps}y_s)`. Explicit 2x2 solves: a generic symbolic QR
    loses about 1e-3 here (pressure entries 1e9 times the spool's)."""
    out = []
    for j in range(Wz.size1() // 4):
        s, p = slice(4 * j, 4 * j + 2), slice(4 * j + 2, 4 * j + 4)
        y_s = _solve2(Wz[s, s], r[s, :])
        out += [y_s, _solve2(Wz[p, p], r[p, :] - Wz[p, s] @ y_s)]
    return ca.vertcat(*out)


def _cylinder_jacobians(config, x, u):
    """SX ``(z_dot, F, U_P, extra)`` and their slopes at the state ``x`` of the held model:
    ``(Gz, Gv, Fz, Fv, Gl, Fl)`` with respect to the cylinder states, the piston velocities
    and the piston positions, taken at free piston positions and velocities ``l, v`` (SX
    symbols returned last)."""
    nz = config.n_cylinder_states
    l_s, v_s = ca.SX.sym("l", 6), ca.SX.sym("v", 6)
    zdot, force, rod, extra = held_cylinders(config, x, u, l_s, v_s)
    z = x[12:12 + nz]
    Gz = ca.project(ca.jacobian(zdot, z), _leg_blocks(6, nz // 6))
    spool_on_pressures = [ca.depends_on(zdot[4 * j + k], z[4 * j + 2:4 * j + 4]) for j in range(6) for k in (0, 1)]
    if any(spool_on_pressures):
        raise ValueError("the linearly implicit step needs spool rates that do not depend on the pressures")
    return (zdot, force, rod, extra), (Gz, ca.jacobian(zdot, v_s), ca.jacobian(force, z),
                                       ca.jacobian(force, v_s), ca.jacobian(zdot, l_s),
                                       ca.jacobian(force, l_s)), (l_s, v_s)


def _held_model(config) -> tuple[Any, Any, int, int, Any, Any, Callable]:
    r"""Symbols ``x``, ``uw = [u; w]``, the sizes ``nx``, ``nz``, the held ``P`` and ``J``
    (from ``w``) and ``rates(xs) -> (f(xs), U_P, [G_z, G_v, F_z, F_v, G_l, F_l])`` of the held
    model at the state ``xs`` (module docstring)."""
    nz, npar = config.n_cylinder_states, config.n_parameter_states
    nx = 12 + nz + npar
    x, uw = ca.SX.sym("x", nx), ca.SX.sym("uw", 6 + N_HELD)
    u, w = uw[:6], uw[6:]
    P, b = ca.reshape(w[:36], 6, 6), w[36:42]
    J, l_0 = ca.reshape(w[42:78], 6, 6), w[78:84]
    values, slopes, free = _cylinder_jacobians(config, x, u)
    parts = ca.Function("held_parts", [x, u, *free], [*values, *slopes])

    def rates(xs):
        zdot, force, rod, extra, *jac = parts(xs, u, l_0 + J @ xs[:6], J @ xs[6:12])
        return ca.vertcat(xs[6:12], P @ force - b, zdot, extra), rod, jac

    return x, uw, nx, nz, P, J, rates


def rosenbrock_dynamics(config, dt: float, method: str = "ros2") -> ca.Function:
    r"""``(x, [u; w]) -> (x_next, U_P)``: one step of ``dt`` (s) of the Rosenbrock ``method``
    (:data:`TABLEAUX`) on the held model (multibody terms ``w`` of
    :func:`stewart_dyn.sim.multirate.held_multibody_terms`, valve commands ``u``, V); ``U_P``
    the rod forces (N) at ``x`` (module docstring)."""
    if method not in TABLEAUX:
        raise ValueError(f"unknown Rosenbrock method {method!r}; known: {sorted(TABLEAUX)}")
    x, uw, nx, nz, P, J, rates = _held_model(config)
    f0, rod0, (Gz, Gv, Fz, Fv, Gl, Fl) = rates(x)
    gamma, a, c, m, new_f = TABLEAUX[method]
    gh = gamma * dt
    Wz = ca.DM.eye(nz) - gh * Gz
    Y_v = _leg_solve(Wz, Gv + gh * Gl)                        # (nz, 6)
    S = Fv + gh * Fl + gh * (Fz @ Y_v)
    Wq = ca.DM.eye(6) - gh * (P @ S @ J)

    def solve(r):
        r_q, r_qd, r_z = r[:6], r[6:12], r[12:12 + nz]
        l_q = J @ r_q
        Y_r = _leg_solve(Wz, r_z + gh * (Gl @ l_q))
        k_qd = ca.solve(Wq, r_qd + gh * (P @ (Fz @ Y_r + Fl @ l_q)))
        k_z = Y_r + gh * (Y_v @ (J @ k_qd))
        return ca.vertcat(r_q + gh * k_qd, k_qd, k_z, r[12 + nz:])

    K: list = []
    F = f0
    for i in range(len(m)):
        if i > 0 and new_f[i]:
            F = rates(x + sum((a_ij * k for a_ij, k in zip(a[i], K) if a_ij != 0.0), ca.SX.zeros(nx)))[0]
        rhs = F + sum((c_ij / dt * k for c_ij, k in zip(c[i], K) if c_ij != 0.0), ca.SX.zeros(nx))
        K.append(gh * solve(rhs))
    x_next = ca.cse(x + sum((m_i * k for m_i, k in zip(m, K) if m_i != 0.0), ca.SX.zeros(nx)))
    return ca.Function(f"{method}_held_step", [x, uw], [x_next, rod0], ["x", "uw"], ["x_next", "U_P"])


def rosenbrock_held_step(slow: ca.Function, config, dt: float, substeps: int, steps: int,
                         method: str = "ros2") -> ca.Function:
    r"""``steps`` multirate steps of ``substeps`` ROS2 steps of ``dt`` (s) each,
    ``(x, u) -> (x_next, U_P)``: the multibody terms ``slow(x)`` evaluated once per
    multirate step and held (:func:`stewart_dyn.sim.integrators.held_step` with the explicit
    method); ``U_P`` at the initial state."""
    step = rosenbrock_dynamics(config, dt, method)
    x, u = ca.MX.sym("x", step.size1_in(0)), ca.MX.sym("u", 6)
    xs, y = ca.MX.sym("x", step.size1_in(0)), ca.MX.sym("uw", 6 + N_HELD)
    x_k, force = step(xs, y)
    for _ in range(substeps - 1):
        x_k = step(x_k, y)[0]
    inner = ca.Function(f"{method}_held_multistep", [xs, y], [x_k, force])
    x_next, force = inner(x, ca.vertcat(u, slow(x)))
    for _ in range(steps - 1):
        x_next = inner(x_next, ca.vertcat(u, slow(x_next)))[0]
    return ca.Function(f"held_{method}_{steps}x{substeps}", [x, u], [x_next, force], ["x", "u"], ["x_next", "U_P"])


def dense_reference_step(config, dt: float) -> ca.Function:
    r"""The same ROS2 step with :math:`W = I - \gamma h A` for the same matrix :math:`A`
    assembled in full and solved densely (a second formulation, for the tests)."""
    x, uw, nx, nz, P, J, rates = _held_model(config)
    f0, _, (Gz, Gv, Fz, Fv, Gl, Fl) = rates(x)
    A = ca.SX.zeros(nx, nx)
    A[:6, 6:12] = ca.DM.eye(6)
    A[6:12, :6] = P @ Fl @ J
    A[12:12 + nz, :6] = Gl @ J
    A[6:12, 6:12] = P @ Fv @ J
    A[6:12, 12:12 + nz] = P @ Fz
    A[12:12 + nz, 6:12] = Gv @ J
    A[12:12 + nz, 12:12 + nz] = Gz
    scale = np.ones(nx)                     # pressures in 10 MPa: W's entries nearer 1
    scale[14:12 + nz:4], scale[15:12 + nz:4] = 1e7, 1e7
    D = ca.DM(np.diag(scale))
    W = ca.densify(ca.DM(np.diag(1.0 / scale)) @ (ca.DM.eye(nx) - GAMMA * dt * A) @ D)
    fw = ca.Function("dense_W", [x, uw], [W, f0])
    xn, un = ca.MX.sym("x", nx), ca.MX.sym("uw", 6 + N_HELD)
    Wn, f0n = fw(xn, un)

    def solve(r):
        return D @ ca.solve(Wn, r / scale)

    k1 = solve(f0n)
    k2 = solve(fw(xn + dt * k1, un)[1] - 2.0 * k1)
    return ca.Function("ros2_dense", [xn, un], [xn + dt * (1.5 * k1 + 0.5 * k2)])


__all__ = ["GAMMA", "rosenbrock_dynamics", "rosenbrock_held_step", "dense_reference_step"]
