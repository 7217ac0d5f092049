r"""Sliding mode controllers: SMC (Eq. 27) and SMCSPO (Eqs. 10-15).

Both produce the decoupled input :math:`\bar u` of Eq. 6 and map it to the valve command
through the nominal model (Eqs. 4-5, :mod:`stewart_dyn.control.decoupling`). Reference
:math:`r = [l_d, \dot l_d, \ddot l_d]`; errors are measured minus desired.

SMC (Eq. 27, decoupled form). Velocity from the measured position by backward
difference, optionally low-passed, :math:`v_k = a v_{k-1} + (1-a)(y_k - y_{k-1})/\Delta t`
with :math:`a = e^{-\Delta t/\tau_v}` (:math:`a = 0` for :math:`\tau_v = 0`);
:math:`e = y - l_d`, :math:`\dot e = v - \dot l_d`, :math:`s = \dot e + c e` and

.. math::

    \alpha_3\bar u = -K\,\mathrm{sat}(s/\varepsilon_s) - c\,\dot e + \ddot l_d,

so that :math:`\dot s = -K\,\mathrm{sat}(s/\varepsilon_s) + \Psi`
(:math:`s/\Psi = 1/(p + K/\varepsilon_s)` in the boundary layer).

SMCSPO (Eqs. 10-15, consistent form; derivation in ``docs/smcspo_derivation.md``).
With the SPO estimates, :math:`\hat e = \hat x_1 - l_d` and the derivative of the estimated
position :math:`\dot{\hat x}_1 = \hat x_2 - \eta` (Eq. 8a),

.. math::

    \dot{\hat e} &= \hat x_2 - \eta - \dot l_d,\qquad \hat s = \dot{\hat e} + c\,\hat e
        \quad\text{(Eq. 10)}\\
    \alpha_3\bar u &= -K\,\mathrm{sat}(\hat s/\varepsilon_s) - c\,\dot{\hat e} + \ddot l_d
        + \zeta - \eta'\eta - \beta\hat\Psi\quad\text{(Eq. 15)}

with :math:`\eta' = \partial\eta/\partial\tilde x_1`. Inside the observer boundary layer
:math:`\zeta - \eta'\eta + c\eta = [k_2/\varepsilon_o + c k_1/\varepsilon_o
- (k_1/\varepsilon_o)^2]\tilde x_1`, the bracket of Eqs. 13 and 15. The result is Eq. 14,
:math:`\dot{\hat s} = -K\,\mathrm{sat}(\hat s/\varepsilon_s) - (k_1/\varepsilon_o)\tilde x_2
+ (1-\beta)\hat\Psi`: the unmeasurable :math:`\tilde x_2` stays in the dynamics and is not
in the law.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca

from ..options import LoopName
from ..exceptions import ConfigurationError
from .base import N_LEGS, DiscreteController, make_controller, sat, split
from .decoupling import estimated_direction, reference_direction, valve_command
from .design import Gains
from .observers import observer_controller, sliding_observer, sliding_perturbation_observer


def _smcspo_law(xh, inn, psi, r, pv):
    """Eqs. 10 and 15 (consistent form, see the module docstring)."""
    l_d, ld_d, ldd_d = r
    e_hat = xh[0] - l_d
    de_hat = xh[1] - inn.eta - ld_d
    s_hat = de_hat + pv.c * e_hat
    accel = (-pv.K * sat(s_hat / pv.eps_s) - pv.c * de_hat + ldd_d
             + inn.zeta - inn.deta * inn.eta - pv.beta * psi)
    return accel / pv.alpha3, {"s_hat": s_hat}


def smcspo(gains: Gains, predict: bool = False) -> DiscreteController:
    """SMC with sliding perturbation observer (Eqs. 8-15), compensation gain ``gains.beta``.

    State ``[x1_hat, x2_hat, x3_hat, sigma_hat]`` (24); diag
    ``("s_hat", "psi_hat", "x2_hat", "ubar", "x1_tilde", "sigma_hat")``. ``predict``: for a
    reading one period old, the SPO's one-step predictor with the held input
    (:func:`~stewart_dyn.control.observers.observer_controller`; state
    ``[x1_hat, x2_hat, x3_hat, ubar_held, sigma_hat]``, 30).
    """
    return observer_controller("smcspo", gains, True, _smcspo_law,
                               ("s_hat", "psi_hat", "x2_hat", "ubar", "x1_tilde", "sigma_hat"), predict)


#: Phase lag (rad) the SMC's velocity filter may add at the loop bandwidth :math:`\lambda_d`.
SMC_FILTER_LAG = math.atan(0.4)


def smc_velocity_time_constant(lambda_d: float) -> float:
    r"""Time constant :math:`\tau_v` (s) of the SMC's first-order velocity filter (Eq. 27).

    The SMC of Eq. 27 needs :math:`\dot e` and sees only positions; a practitioner
    low-passes the backward difference. The rule: the filter may lag by at most
    :data:`SMC_FILTER_LAG` (21.8 deg) at the loop's bandwidth :math:`c = \lambda_d`,
    :math:`\tau_v = \tan(\mathrm{lag})/\lambda_d = 0.4/\lambda_d` (20 ms at
    :math:`\lambda_d` = 20 rad/s), i.e. a corner at 2.5 :math:`\lambda_d`. At 100 Hz
    it divides the white-noise variance of the difference by
    :math:`(1+a)/(1-a)` = 4 (:math:`a = e^{-\Delta t/\tau_v}`).
    """
    if not (isinstance(lambda_d, (int, float)) and math.isfinite(lambda_d) and lambda_d > 0):
        raise ConfigurationError(f"'lambda_d' must be a finite number > 0, got {lambda_d!r}")
    return math.tan(SMC_FILTER_LAG) / lambda_d


def sliding_mode_controller(gains: Gains) -> DiscreteController:
    """SMC of Eq. 27 on the measured position (see the module docstring).

    State ``[y_prev(6), v(6), sigma_hat(6)]`` (previous measurement in m, filtered
    velocity in m/s, direction of the nominal column), initialised to
    ``[y0, 0, sigma(r0)]`` (plant at rest); diag ``("s_hat", "x2_hat", "ubar",
    "sigma_hat")`` with ``s_hat`` the measured sliding variable (m/s).
    """
    dt = gains.dt

    def body(x, y, r, pv):
        y_prev, v_prev, sigma_prev = split(x, 3)
        l_d, ld_d, ldd_d = split(r, 3)
        a = ca.if_else(pv.tau_v > 0, ca.exp(-dt / ca.fmax(pv.tau_v, 1e-300)), 0.0)
        v = a * v_prev + (1 - a) * (y - y_prev) / dt
        de = v - ld_d
        s = de + pv.c * (y - l_d)
        ubar = (-pv.K * sat(s / pv.eps_s) - pv.c * de + ldd_d) / pv.alpha3
        sigma = estimated_direction(sigma_prev, v, pv)
        u, ubar_app = valve_command(ubar, v, sigma, pv)
        return ca.vertcat(y, v, sigma), u, ca.vertcat(s, v, ubar_app, sigma)

    def init_body(y0, r0, pv):
        return ca.vertcat(y0, ca.SX.zeros(N_LEGS), reference_direction(r0))

    return make_controller("smc", 3 * N_LEGS, body, init_body, gains.param_vector(), dt,
                           ("s_hat", "x2_hat", "ubar", "sigma_hat"))


#: Builders by name.
CONTROLLERS: dict[str, Callable[..., DiscreteController]] = {
    "so": sliding_observer,
    "spo": sliding_perturbation_observer,
    "smc": sliding_mode_controller,
    "smcspo": smcspo,
}


#: Controllers built on an observer, which can predict a stale reading (``predict``).
PREDICTORS = ("so", "spo", "smcspo")


def build_controller(name: LoopName, gains: Gains, *, predict: bool = False) -> DiscreteController:
    """The controller ``name`` (one of :data:`CONTROLLERS`) for ``gains``; ``predict``: the
    observer's one-step predictor for a reading one period old (:data:`PREDICTORS` only)."""
    if name not in CONTROLLERS:
        raise ConfigurationError(f"unknown controller '{name}', choose one of {sorted(CONTROLLERS)}")
    if predict and name not in PREDICTORS:
        raise ConfigurationError(f"predict=True needs an observer-based controller {list(PREDICTORS)}, "
                                 f"got '{name}'")
    return CONTROLLERS[name](gains, predict=True) if predict else CONTROLLERS[name](gains)
