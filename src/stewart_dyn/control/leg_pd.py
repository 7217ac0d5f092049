r"""A leg-space PD controller: the simplest :class:`DiscreteController`, for plant tests
and identification experiments.

.. math::

    U_{A,j} = \mathrm{clip}\big(k_{p,j} (l_{d,j} - y_j) + k_{d,j}(\dot l_{d,j} - \hat{\dot l}_j)
              + u_{ff,j},\ \pm u_{max}\big),\qquad
    \hat{\dot l}_j = (y_j - y_{j,prev})/\Delta t

(V, with :math:`k_p` in V/m and :math:`k_d` in V s/m). Parameter vector
``p = [k_p (6), k_d (6), u_max, u_ff (6)]``; :func:`pd_params` builds it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import N_REFERENCE, DiscreteController

N_PD_PARAMS = 19
#: The entries of :func:`pd_params` by name (ranges: :data:`~.base.PARAM_BOUNDS`).
PD_PARAM_NAMES = tuple(f"{n}[{j}]" for n in ("kp", "kd") for j in range(6)) + ("u_max",) + tuple(
    f"u_ff[{j}]" for j in range(6))


def pd_params(kp, kd, u_max: float = 10.0, feedforward=None) -> np.ndarray:
    """The parameter vector of :func:`leg_pd_controller` (scalars apply to every leg)."""
    ff = np.zeros(6) if feedforward is None else feedforward
    return np.concatenate([np.broadcast_to(np.asarray(kp, float), (6,)),
                           np.broadcast_to(np.asarray(kd, float), (6,)), [u_max],
                           np.broadcast_to(np.asarray(ff, float), (6,))])


def leg_pd_controller(kp=40.0, kd=2.0, u_max: float = 10.0, feedforward=None,
                      dt: float = 0.01) -> DiscreteController:
    """A PD controller on each leg length with backward-difference velocity; a non-finite gain
    or ``u_max`` <= 0 (:data:`~.base.PARAM_BOUNDS`) is a project error."""
    x, y, r = ca.SX.sym("x", 6), ca.SX.sym("y", 6), ca.SX.sym("r", N_REFERENCE)
    p = ca.SX.sym("p", N_PD_PARAMS)
    vel = (y - x) / dt
    kp_, kd_, u_ff = p[0:6], p[6:12], p[13:19]
    u = ca.fmin(ca.fmax(kp_ * (r[:6] - y) + kd_ * (r[6:12] - vel) + u_ff, -p[12]), p[12])
    step = ca.Function("leg_pd", [x, y, r, p], [y, u, vel], ["x", "y", "r", "p"], ["x_next", "u", "diag"])
    y0, r0, p0 = ca.SX.sym("y0", 6), ca.SX.sym("r0", N_REFERENCE), ca.SX.sym("p", N_PD_PARAMS)
    init = ca.Function("leg_pd_init", [y0, r0, p0], [y0 - dt * r0[6:12]], ["y0", "r0", "p"], ["x0"])
    ctrl = DiscreteController(name="leg_pd", step=step, init=init, dt=dt,
                              params=pd_params(kp, kd, u_max, feedforward), diag_names=("velocity",),
                              param_names=PD_PARAM_NAMES)
    ctrl.checked_params(ctrl.params, 1)          # finite, u_max > 0
    return ctrl
