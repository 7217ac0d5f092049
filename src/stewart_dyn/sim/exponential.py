r"""An exponential Runge-Kutta step for states with a stiff part linear in themselves.

For :math:`\dot x = f(x, u)` whose rows :math:`R` (``rows``) have a stiff part linear in
themselves, :math:`\dot x_R = c\,x_R + N(x, u)` with a rate :math:`c(x, u) \le 0` (1/s; the
LuGre bristles' :math:`-a(v)`, :mod:`stewart_dyn.hydraulics.lugre`), the rate is frozen at
the start of a step, :math:`c = c(x_0, u)`, and that part is integrated exactly: ETDRK4 of
S. M. Cox and P. C. Matthews ("Exponential time differencing for stiff systems",
J. Comput. Phys. 176, 2002), per row of :math:`R` with :math:`y = ch`, :math:`N = f - c\,x`
(the other rows: :math:`c = 0`, where it is the classical RK4 step):

.. math::

    a = e^{y/2}x_0 + \tfrac{h}{2}\varphi_1(\tfrac{y}{2})N(x_0),\quad
    b = e^{y/2}x_0 + \tfrac{h}{2}\varphi_1(\tfrac{y}{2})N(a),\quad
    d = e^{y/2}a + \tfrac{h}{2}\varphi_1(\tfrac{y}{2})\big(2N(b) - N(x_0)\big),

    x^+ = e^{y}x_0 + h\big[(\varphi_1 - 3\varphi_2 + 4\varphi_3)N(x_0)
          + 2(\varphi_2 - 2\varphi_3)\big(N(a) + N(b)\big) + (4\varphi_3 - \varphi_2)N(d)\big]

with :math:`\varphi_k(y) = \sum_{j \ge 0} y^j/(j + k)!` (:func:`phi_functions`). For any
:math:`y \le 0` the linear part is damped, not amplified: the step is stable however stiff the
bristles (:math:`|y| \gg 1`), where an explicit step needs :math:`|y| < 2.79`.

Of higher order in the other rows, the Lawson (integrating-factor) form of an explicit
Runge-Kutta method (J. D. Lawson, "Generalized Runge-Kutta processes for stable systems with
large Lipschitz constants", SIAM J. Numer. Anal. 4(3), 1967; :func:`lawson_rk_step`): the
method applied to :math:`y(t) = e^{-(t - t_0)c}x(t)`, whose rate
:math:`e^{-(t - t_0)c}N(x)` has no stiff linear part, so that with the tableau
:math:`(a_{ij}, b_i, c_i)` of :mod:`stewart_dyn.sim.integrators`

.. math::

    X_i = e^{c_i h c}x_0 + h\sum_{j<i} a_{ij}\,e^{(c_i - c_j)hc}\,N(X_j),\qquad
    x^+ = e^{hc}x_0 + h\sum_i b_i\,e^{(1 - c_i)hc}\,N(X_i),

of the method's classical order for the frozen rate (the same ODE, rewritten). Two costs of
that form where :math:`|ch| \gg 1`: its quadrature of the forcing is the method's, not exact
(the steady deflection of a bristle sliding at :math:`ch` = -10 comes out 13 % high with
Butcher's RK6), and a stage taken from a later node (:math:`c_j > c_i`: Butcher's RK6 takes
stage 4, :math:`c = 1/3`, from stage 3, :math:`c = 2/3`) carries a growing factor
:math:`e^{|c|h/3}`.
"""

from __future__ import annotations

import math

import casadi as ca

from .integrators import TABLEAUX

#: Below this :math:`|y|` the :math:`\varphi_k` are summed as series (16 terms, truncation
#: below 1e-14), above it taken from their closed forms (cancellation below 1e-15).
SERIES_BELOW = 1.0
SERIES_TERMS = 16


def phi_functions(y):
    r"""``(e^y, phi_1(y), phi_2(y), phi_3(y))`` of a CasADi expression ``y`` (elementwise):
    :math:`\varphi_1 = (e^y - 1)/y`, :math:`\varphi_2 = (e^y - 1 - y)/y^2`,
    :math:`\varphi_3 = (e^y - 1 - y - y^2/2)/y^3`, by series near 0."""
    small = ca.fabs(y) < SERIES_BELOW
    safe = ca.if_else(small, -SERIES_BELOW, y)       # the closed forms stay finite off their branch
    e, e_safe = ca.exp(y), ca.exp(safe)
    closed = ((e_safe - 1) / safe, (e_safe - 1 - safe) / safe**2, (e_safe - 1 - safe - safe**2 / 2) / safe**3)
    out = []
    for k, direct in zip((1, 2, 3), closed):
        series = sum(y**j / math.factorial(j + k) for j in range(SERIES_TERMS))
        out.append(ca.if_else(small, series, direct))
    return (e, *out)


def etd_rk4_step(f: ca.Function, decay: ca.Function, rows: slice, dt: float, steps: int = 1) -> ca.Function:
    r"""``steps`` ETDRK4 steps of ``f`` over ``steps * dt`` (s) with the input held (module
    docstring): ``(x, u) -> (x_next, U_P)``, ``U_P`` ``f``'s second output at the initial
    state; ``decay(x, u)`` gives the rates :math:`c` (1/s) of the rows ``rows`` of ``x``."""
    xs, us = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", f.size1_in(1))
    n = f.size1_in(0)
    c = ca.SX.zeros(n)
    c[rows] = decay(xs, us)
    # e^y, phi_1..3 at y = c h and e^(y/2), phi_1(y/2): their values at c = 0 outside ``rows``
    e, p1, p2, p3, e2, half = (ca.SX(ca.DM.ones(n) * v) for v in (1.0, 1.0, 0.5, 1 / 6, 1.0, 1.0))
    e[rows], p1[rows], p2[rows], p3[rows] = phi_functions(c[rows] * dt)
    e2[rows], half[rows] = phi_functions(c[rows] * dt / 2)[:2]
    q = dt / 2 * half

    def remainder(state):
        return f(state, us)[0] - c * state

    n1 = remainder(xs)
    a = e2 * xs + q * n1
    n2 = remainder(a)
    b = e2 * xs + q * n2
    n3 = remainder(b)
    d = e2 * a + q * (2 * n3 - n1)
    n4 = remainder(d)
    x_next = e * xs + dt * ((p1 - 3 * p2 + 4 * p3) * n1 + 2 * (p2 - 2 * p3) * (n2 + n3) + (4 * p3 - p2) * n4)
    return _repeated(f, ca.Function("etd_rk4_single", [xs, us], [ca.cse(x_next)]), steps, "etd_rk4")


def _repeated(f: ca.Function, single: ca.Function, steps: int, name: str) -> ca.Function:
    """``(x, u) -> (x_next, U_P)``: ``steps`` calls of the one-step function ``single``,
    ``U_P`` ``f``'s second output at the initial state."""
    x, u = ca.MX.sym("x", f.size1_in(0)), ca.MX.sym("u", f.size1_in(1))
    x_k, force = single(x, u), f(x, u)[1]
    for _ in range(steps - 1):
        x_k = single(x_k, u)
    return ca.Function(f"{name}_step_{steps}", [x, u], [x_k, force], ["x", "u"], ["x_next", "U_P"])


def lawson_rk_step(f: ca.Function, decay: ca.Function, rows: slice, dt: float, steps: int = 1,
                   method: str = "rk6") -> ca.Function:
    r"""``steps`` Lawson steps of the explicit ``method`` (a tableau of
    :data:`stewart_dyn.sim.integrators.TABLEAUX`) of ``f`` over ``steps * dt`` (s), the input
    held (module docstring): ``(x, u) -> (x_next, U_P)``, ``U_P`` ``f``'s second output at the
    initial state; ``decay(x, u)`` gives the rates :math:`c \le 0` (1/s) of the rows ``rows``
    of ``x``, frozen over each step (the other rows: the classical method)."""
    A, b = TABLEAUX[method]
    nodes = [sum(row) for row in A]
    xs, us = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", f.size1_in(1))
    rate = ca.SX.zeros(f.size1_in(0))
    rate[rows] = decay(xs, us)

    def factor(fraction: float):
        r""":math:`e^{\text{fraction}\,h c}` (1 where the fraction is 0)."""
        return ca.exp(rate * (fraction * dt)) if fraction != 0.0 else 1.0

    def weighted(weights, at: float, ks):
        return dt * sum(w * factor(at - nodes[j]) * ks[j] for j, w in enumerate(weights) if w != 0.0)

    ks: list = []
    for i, row in enumerate(A):
        stage = factor(nodes[i]) * xs + weighted(row, nodes[i], ks) if row else xs
        ks.append(f(stage, us)[0] - rate * stage)
    x_next = factor(1.0) * xs + weighted(b, 1.0, ks)
    return _repeated(f, ca.Function(f"lawson_{method}_single", [xs, us], [ca.cse(x_next)]), steps,
                     f"lawson_{method}")


def exponential_held_step(slow: ca.Function, fast: ca.Function, decay: ca.Function, rows: slice, dt: float,
                          substeps: int, steps: int, method: str = "rk4") -> ca.Function:
    r"""``steps`` multirate steps (:func:`stewart_dyn.sim.integrators.held_step`) whose
    ``substeps`` inner steps of ``dt`` (s) on the held model ``fast``, with the rates ``decay``
    of its rows ``rows``, are :func:`etd_rk4_step` (``method="rk4"``) or
    :func:`lawson_rk_step` (another tableau of :data:`~stewart_dyn.sim.integrators.TABLEAUX`)."""
    if method not in TABLEAUX:
        raise ValueError(f"unknown exponential step {method!r}; known: {sorted(TABLEAUX)}")
    x, u = ca.MX.sym("x", fast.size1_in(0)), ca.MX.sym("u", fast.size1_in(1) - slow.size1_out(0))
    if method == "rk4":
        inner, name = etd_rk4_step(fast, decay, rows, dt, substeps), "etd_rk4"
    else:
        inner, name = lawson_rk_step(fast, decay, rows, dt, substeps, method), f"lawson_{method}"
    x_next, force = inner(x, ca.vertcat(u, slow(x)))
    for _ in range(steps - 1):
        x_next = inner(x_next, ca.vertcat(u, slow(x_next)))[0]
    return ca.Function(f"held_{name}_{steps}x{substeps}", [x, u], [x_next, force], ["x", "u"], ["x_next", "U_P"])


__all__ = ["etd_rk4_step", "exponential_held_step", "lawson_rk_step", "phi_functions"]
