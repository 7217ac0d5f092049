r"""A leg-space PD controller: the simplest :class:`DiscreteController`, for plant tests.

.. math::

    U_{A,j} = \mathrm{clip}\big(k_p (l_{d,j} - y_j) + k_d(\dot l_{d,j} - \hat{\dot l}_j)
              + u_{ff,j},\ \pm u_{max}\big),\qquad
    \hat{\dot l}_j = (y_j - y_{j,prev})/\Delta t

(V, with :math:`k_p` in V/m and :math:`k_d` in V s/m); ``p = [k_p, k_d, u_max, u_ff (6)]``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import DiscreteController


def leg_pd_controller(kp: float = 40.0, kd: float = 2.0, u_max: float = 10.0,
                      feedforward=None, dt: float = 0.01) -> DiscreteController:
    """A PD controller on each leg length with backward-difference velocity."""
    x, y, r = ca.SX.sym("x", 6), ca.SX.sym("y", 6), ca.SX.sym("r", 18)
    p = ca.SX.sym("p", 9)
    vel = (y - x) / dt
    u_ff = ca.vertcat(*[p[3 + j] for j in range(6)])
    u = ca.fmin(ca.fmax(p[0] * (r[:6] - y) + p[1] * (r[6:12] - vel) + u_ff, -p[2]), p[2])
    step = ca.Function("leg_pd", [x, y, r, p], [y, u, vel], ["x", "y", "r", "p"], ["x_next", "u", "diag"])
    y0, r0, p0 = ca.SX.sym("y0", 6), ca.SX.sym("r0", 18), ca.SX.sym("p", 9)
    init = ca.Function("leg_pd_init", [y0, r0, p0], [y0 - dt * r0[6:12]], ["y0", "r0", "p"], ["x0"])
    ff = np.zeros(6) if feedforward is None else np.asarray(feedforward, dtype=float)
    return DiscreteController(name="leg_pd", step=step, init=init, dt=dt,
                              params=np.concatenate([[kp, kd, u_max], ff]), diag_names=("velocity",))
