r"""Explicit Runge-Kutta steps of a plant ``f(x, u) -> (xdot, U_P)`` with the input held.

A method is a Butcher tableau :math:`(A, b)` with :math:`c_i = \sum_j a_{ij}`; a step of
size :math:`h` from :math:`x` is

.. math::

    k_i = f\Big(x + h\sum_{j<i} a_{ij} k_j,\ u\Big), \qquad x^+ = x + h\sum_i b_i k_i

(autonomous: the input :math:`u` is held over the step, zero-order hold). Nothing is
assumed about the state beyond ``f``'s signature (extra constant states are carried
along). Two methods:

``"rk4"``
    classical Runge-Kutta, 4 stages, order 4; real-axis stability interval [-2.79, 0].
    The experiment plant's step (0.2 ms) is bounded by the phase accuracy on its
    self-sustained oil-column oscillation (105-120 Hz) and by the seal friction at rest
    (about -5.4e3 1/s, h lambda = -1.1; ``benchmarks/step_bound.py``).
``"rk6"``
    Butcher's 7-stage method of order 6 (J. C. Butcher, "On Runge-Kutta processes of high
    order", J. Austral. Math. Soc. 4, 1964). The simulation plant's step is bounded by
    accuracy (its fastest mode is about -55 1/s): two rk6 steps per 10 ms controller
    period (14 evaluations) are 3.5x more accurate over a GA population than five rk4
    steps (20), ``benchmarks/step_decisions.py``.
"""

from __future__ import annotations

import casadi as ca

#: Butcher tableaux ``(A rows below the diagonal, b)``.
TABLEAUX: dict[str, tuple[list[list[float]], list[float]]] = {
    "rk4": ([[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]], [1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    "rk6": ([[], [1 / 3], [0.0, 2 / 3], [1 / 12, 1 / 3, -1 / 12],
             [-1 / 16, 9 / 8, -3 / 16, -3 / 8], [0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2],
             [9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11]],
            [11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120]),
}
#: Order of each method (its local error is O(h^(order + 1))).
ORDER = {"rk4": 4, "rk6": 6}
#: The method of each plant kind (:func:`stewart_dyn.sim.plant.control_period`).
PLANT_METHOD = {"simulation": "rk6", "experiment": "rk4"}


def rk_step(f: ca.Function, dt: float, steps: int = 1, method: str = "rk4") -> ca.Function:
    """``steps`` steps of ``method`` over ``steps * dt`` (s): ``(x, u) -> (x_next, U_P)``.

    ``U_P`` is ``f``'s second output at the initial ``(x, u)``, taken from the first stage
    (no extra evaluation). The steps after the first are unrolled calls of one step
    function (measured 10 % faster than a ``mapaccum`` loop, which copies the state).
    """
    if method not in TABLEAUX:
        raise ValueError(f"unknown Runge-Kutta method {method!r}; known: {sorted(TABLEAUX)}")
    A, b = TABLEAUX[method]
    x, u = ca.MX.sym("x", f.size1_in(0)), ca.MX.sym("u", f.size1_in(1))

    def advance(x0, k1):
        ks = [k1]
        for row in A[1:]:
            ks.append(f(x0 + dt * sum(a * k for a, k in zip(row, ks) if a != 0.0), u)[0])
        return x0 + dt * sum(w * k for w, k in zip(b, ks) if w != 0.0)

    k1, force = f(x, u)
    x_next = advance(x, k1)
    if steps > 1:
        single = ca.Function(f"{method}_single", [x, u], [advance(x, f(x, u)[0])])
        for _ in range(steps - 1):
            x_next = single(x_next, u)
    return ca.Function(f"{method}_step_{steps}", [x, u], [x_next, force], ["x", "u"], ["x_next", "U_P"])


def held_step(slow: ca.Function, fast: ca.Function, dt: float, substeps: int, steps: int,
              method: str = "rk4", constant: slice | None = None) -> ca.Function:
    r"""``steps`` multirate steps: ``(x, u) -> (x_next, U_P)`` over ``steps * substeps * dt`` (s).

    Each step evaluates the slow terms once, :math:`w = \mathrm{slow}(x)`, and holds them
    with the input over ``substeps`` steps of ``method`` (size ``dt``) of
    :math:`\dot x = \mathrm{fast}(x, [u; w])` (:mod:`stewart_dyn.sim.multirate`). ``U_P`` is
    ``fast``'s second output at the initial state.

    ``constant``: rows of ``x`` whose rate ``fast`` gives as zero (a drawn plant's parameter
    block); they are held with the input instead of being carried through every stage sum
    (:func:`without_constant_rows`). The other rows take the same operations, so the result
    is the same to the bit (:math:`x + h\cdot 0 = x`), at fewer instructions.
    """
    x, u = ca.MX.sym("x", fast.size1_in(0)), ca.MX.sym("u", fast.size1_in(1) - slow.size1_out(0))
    if constant is None:
        inner = rk_step(fast, dt, substeps, method)
        x_next, force = inner(x, ca.vertcat(u, slow(x)))
        for _ in range(steps - 1):
            x_next = inner(x_next, ca.vertcat(u, slow(x_next)))[0]
    else:
        start, stop = _bounds(x.size1(), constant)
        inner = rk_step(without_constant_rows(fast, constant), dt, substeps, method)
        held = x[start:stop]
        y, force = inner(ca.vertcat(x[:start], x[stop:]), ca.vertcat(u, slow(x), held))
        for _ in range(steps - 1):
            y = inner(y, ca.vertcat(u, slow(ca.vertcat(y[:start], held, y[start:])), held))[0]
        x_next = ca.vertcat(y[:start], held, y[start:])
    return ca.Function(f"held_{method}_{steps}x{substeps}", [x, u], [x_next, force], ["x", "u"], ["x_next", "U_P"])


def _bounds(n: int, rows: slice) -> tuple[int, int]:
    """``(start, stop)`` of the contiguous ``rows`` of a state of ``n`` entries."""
    start, stop, step = rows.indices(n)
    if step != 1 or not 0 <= start < stop <= n:
        raise ValueError(f"constant rows must be a non-empty contiguous slice of the {n} states, got {rows}")
    return start, stop


def without_constant_rows(fast: ca.Function, constant: slice) -> ca.Function:
    r"""``fast`` on the rows of its state outside ``constant``: ``(y, [v; c]) -> (ydot, U_P)``
    with ``x`` the state made of ``y`` and ``c`` (the constant rows, appended to ``fast``'s
    second input ``v``), ``ydot`` ``fast``'s rates of ``y``; the same name (a leaf SX function,
    as :mod:`stewart_dyn.sim.mixed` converts by name)."""
    n, n_v = fast.size1_in(0), fast.size1_in(1)
    start, stop = _bounds(n, constant)
    y, held = ca.SX.sym("y", n - (stop - start)), ca.SX.sym("v", n_v + stop - start)
    xdot, force = fast(ca.vertcat(y[:start], held[n_v:], y[start:]), held[:n_v])
    return ca.Function(fast.name(), [y, held], [ca.vertcat(xdot[:start], xdot[stop:]), force],
                       fast.name_in(), fast.name_out())
