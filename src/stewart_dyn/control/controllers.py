r"""Sliding mode controllers: SMC (Eq. 27) and SMCSPO (Eqs. 10-15).

Both produce the decoupled input :math:`\bar u` of Eq. 6 and map it to the valve command
through the nominal model (Eqs. 4-5, :mod:`stewart_dyn.control.decoupling`). Reference
:math:`r = [l_d, \dot l_d, \ddot l_d, f_g]`, :math:`f_g` the rod forces holding the
platform's weight at the reference pose (N); errors are measured minus desired.

SMC (Eq. 27, decoupled form). Velocity from the measured position by backward
difference, optionally low-passed, :math:`v_k = a v_{k-1} + (1-a)(y_k - y_{k-1})/\Delta t`
with :math:`a = e^{-\Delta t/\tau_v}` (:math:`a = 0` for :math:`\tau_v = 0`);
:math:`e = y - l_d`, :math:`\dot e = v - \dot l_d`, :math:`s = \dot e + c e` and

.. math::

    \alpha_3\bar u = -K\,\mathrm{sat}(s/\varepsilon_s) - c\,\dot e + \ddot l_d,

so that :math:`\dot s = -K\,\mathrm{sat}(s/\varepsilon_s) + \Psi`
(:math:`s/\Psi = 1/(p + K/\varepsilon_s)` in the boundary layer). A static perturbation
:math:`\Psi_0` (the weight, :math:`-F/M_{TL}`) then leaves the error
:math:`e = \varepsilon_s\Psi_0/(cK) = \Psi_0/\lambda_d^2` (Eq. 18 gains): measured -9.4 to
-9.6 mm per leg on the simulation plant at :math:`\lambda_d` = 20 rad/s. The practitioner's
SMC (``gravity_ff = 1``, the evaluation's default for SMC on force-source cylinders, see
:meth:`stewart_dyn.studies.evaluation.Run.feeds_gravity_forward`) therefore adds the model's
gravity holding force to Eq. 5, :math:`U_A = (M_{TL}\alpha_3\bar u + C_{TL}v + f_g)/K_{SV}`;
``gravity_ff = 0`` is the bare Eq. 27 of the paper.

Direction of the SMC's nominal column (:mod:`~stewart_dyn.control.decoupling`: the raw
difference of the readings, 2.83 mm/s of noise, is too noisy for the 2 mm/s hysteresis): a
complementary estimate, the reference rate plus the low-passed measured rate error,

.. math::

    w_k = a_d w_{k-1} + (1-a_d)\Big(\frac{y_k - y_{k-1}}{\Delta t} - \dot l_{d,k}\Big),
    \qquad \hat\sigma_k = \sigma(\hat\sigma_{k-1},\ \dot l_{d,k} + w_k),

:math:`a_d = e^{-\Delta t/\tau_d}`, :math:`\tau_d` = :data:`DIRECTION_FILTER_TIME`. The
reversals of the motion come with the (noise-free) reference, on time; motion away from it
(a leg sagging under its load, a disturbance) within :math:`\tau_d`.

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

from ..core.options import LoopName
from ..core.exceptions import ConfigurationError
from .base import N_LEGS, REFERENCE_SIGNALS, DiscreteController, make_controller, sat, split
from .decoupling import estimated_direction, reference_direction, valve_command
from .gains import Gains
from .observers import observer_controller, sliding_observer, sliding_perturbation_observer


def _smcspo_law(xh, inn, psi, r, pv):
    """Eqs. 10 and 15 (consistent form, see the module docstring)."""
    l_d, ld_d, ldd_d, _ = r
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


#: :math:`\tau_d` (s) of the SMC's direction estimate (module docstring). The difference of
#: readings with white noise :math:`\sigma_y`, low-passed with :math:`a = e^{-\Delta t/\tau}`,
#: keeps the noise :math:`(1-a)\sqrt{2/(1+a)}\,\sigma_y/\Delta t`: 0.195 mm/s at 0.1 s
#: (20 um, 100 Hz), ten times below the 2 mm/s hysteresis (0.38 mm/s at 0.05 s, 0.88 mm/s
#: at the velocity filter's 20 ms, 2.83 mm/s unfiltered).
DIRECTION_FILTER_TIME = 0.1

#: Phase lag (rad) the SMC's velocity filter may add at the loop bandwidth :math:`\lambda_d`.
SMC_FILTER_LAG = math.atan(0.4)


def smc_velocity_time_constant(lambda_d: float) -> float:
    r"""Time constant :math:`\tau_v` (s) of the SMC's first-order velocity filter (Eq. 27).

    The SMC of Eq. 27 needs :math:`\dot e` and sees only positions; a practitioner
    low-passes the backward difference. The rule: the filter may lag by at most
    :data:`SMC_FILTER_LAG` (21.8 deg) at the loop's bandwidth :math:`c = \lambda_d`,
    :math:`\tau_v = \tan(\mathrm{lag})/\lambda_d = 0.4/\lambda_d` (20 ms at
    :math:`\lambda_d` = 20 rad/s), i.e. a corner at 2.5 :math:`\lambda_d`. At 100 Hz
    it lowers the noise of the difference of readings with white noise :math:`\sigma_y`
    from :math:`\sqrt2\sigma_y/\Delta t` to :math:`(1-a)\sqrt{2/(1+a)}\,\sigma_y/\Delta t`
    (:math:`a = e^{-\Delta t/\tau_v}`): 2.83 to 0.88 mm/s for 20 um.
    """
    if not (isinstance(lambda_d, (int, float)) and math.isfinite(lambda_d) and lambda_d > 0):
        raise ConfigurationError(f"'lambda_d' must be a finite number > 0, got {lambda_d!r}")
    return math.tan(SMC_FILTER_LAG) / lambda_d


def sliding_mode_controller(gains: Gains) -> DiscreteController:
    r"""SMC of Eq. 27 on the measured position (see the module docstring).

    State ``[y_prev(6), v(6), w(6), sigma_hat(6)]`` (previous measurement in m, filtered
    velocity in m/s, low-passed rate error of the direction estimate in m/s, direction of
    the nominal column), initialised to ``[y0, 0, 0, sigma(r0)]`` (plant at rest), the last
    12 the direction's; diag ``("s_hat", "x2_hat", "ubar", "sigma_hat", "direction_rate")``
    with ``s_hat`` the measured sliding variable (m/s) and ``direction_rate``
    :math:`\dot l_d + w` (m/s). ``gains.gravity_ff`` adds the holding force :math:`f_g` of
    ``r`` to the valve command (module docstring).
    """
    dt = gains.dt
    a_d = math.exp(-dt / DIRECTION_FILTER_TIME)

    def body(x, y, r, pv):
        y_prev, v_prev, w_prev, sigma_prev = split(x, 4)
        l_d, ld_d, ldd_d, f_g = split(r, len(REFERENCE_SIGNALS))
        a = ca.if_else(pv.tau_v > 0, ca.exp(-dt / ca.fmax(pv.tau_v, 1e-300)), 0.0)
        rate = (y - y_prev) / dt
        v = a * v_prev + (1 - a) * rate
        de = v - ld_d
        s = de + pv.c * (y - l_d)
        ubar = (-pv.K * sat(s / pv.eps_s) - pv.c * de + ldd_d) / pv.alpha3
        w = a_d * w_prev + (1 - a_d) * (rate - ld_d)
        sigma = estimated_direction(sigma_prev, ld_d + w, pv)
        u, ubar_app = valve_command(ubar, v, sigma, pv, holding_force=f_g)
        return ca.vertcat(y, v, w, sigma), u, ca.vertcat(s, v, ubar_app, sigma, ld_d + w)

    def init_body(y0, r0, pv):
        return ca.vertcat(y0, ca.SX.zeros(2 * N_LEGS), reference_direction(r0))

    return make_controller("smc", 4 * N_LEGS, body, init_body, gains.param_vector(), dt,
                           ("s_hat", "x2_hat", "ubar", "sigma_hat", "direction_rate"),
                           n_direction_states=2 * N_LEGS)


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
    if not isinstance(gains, Gains):
        raise ConfigurationError(f"build_controller: gains must be a Gains (e.g. gains_from_lambda(...)), "
                                 f"got {type(gains).__name__}")
    if not isinstance(predict, bool):
        raise ConfigurationError(f"build_controller: predict = {predict!r} must be True or False")
    if predict and name not in PREDICTORS:
        raise ConfigurationError(f"predict=True needs an observer-based controller {list(PREDICTORS)}, "
                                 f"got '{name}'")
    return CONTROLLERS[name](gains, predict=True) if predict else CONTROLLERS[name](gains)
