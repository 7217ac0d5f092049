r"""Sliding observer (SO) and sliding perturbation observer (SPO), Eqs. 7-9 and 16.

Continuous observer (Eq. 8, :math:`\tilde x_1 = \hat x_1 - x_1`, position only):

.. math::

    \dot{\hat x}_1 &= \hat x_2 - \eta,\qquad
        \eta = k_1\,\mathrm{sat}(\tilde x_1/\varepsilon_o) + \alpha_1\tilde x_1 \\
    \dot{\hat x}_2 &= \alpha_3\bar u - \zeta + \hat\Psi,\qquad
        \zeta = k_2\,\mathrm{sat}(\tilde x_1/\varepsilon_o) + \alpha_2\tilde x_1 \\
    \dot{\hat x}_3 &= \alpha_3^2(-\hat x_3 + \alpha_3\hat x_2 + \bar u),\qquad
        \hat\Psi = \alpha_3(-\hat x_3 + \alpha_3\hat x_2)\quad\text{(Eq. 9)}

(Eq. 16: :math:`\mathrm{sat}` is linear, :math:`\tilde x_1/\varepsilon_o`, inside the boundary
layer). The SO is the same observer without the perturbation state
(:math:`\hat\Psi \equiv 0`, no :math:`\hat x_3`). Eqs. 8b-9 imply
:math:`\dot{\hat\Psi} = -\alpha_3^2\zeta`: the SPO integrates the innovation.

Discretization (sample period :math:`\Delta t`). The innovation terms :math:`\eta, \zeta` are
evaluated from the sample :math:`y_k` and held over the period together with
:math:`\bar u_k`; the remaining linear part :math:`\dot{\hat x} = A\hat x + w` is integrated
exactly. :math:`A` is nilpotent (:math:`A^3 = 0`; SPO
:math:`A = [[0,1,0],[0,\alpha_3^2,-\alpha_3],[0,\alpha_3^3,-\alpha_3^2]]`, SO
:math:`A = [[0,1],[0,0]]`), so the zero-order-hold map is the finite series

.. math::

    \hat x_{k+1} = (I + A\Delta t + \tfrac12 A^2\Delta t^2)\hat x_k
        + (I\Delta t + \tfrac12 A\Delta t^2 + \tfrac16 A^2\Delta t^3)\,w_k .

Between samples the observer thus extrapolates the measurement with its own model, which
makes the sampled error dynamics independent of the plant's motion; with Eq. 18 gains at
:math:`\lambda_d\Delta t = 0.2` the measured frequency responses agree with the continuous
boundary-layer transfer functions within 0.1 dB up to :math:`\omega = 0.5\lambda_d`
(:mod:`stewart_dyn.control.sampled_response`).

The observer-only controllers ``"so"`` and ``"spo"`` command the model-inverse
feed-forward :math:`\bar u = \ddot l_d/\alpha_3` (no feedback) so that an observer can be
run on any plant and its estimates compared with the truth; the closed-loop use of the
SPO is :func:`stewart_dyn.control.controllers.smcspo`.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import casadi as ca

from .base import N_LEGS, REFERENCE_SIGNALS, DiscreteController, ParamView, make_controller, sat, split
from .decoupling import estimated_direction, reference_direction, valve_command
from .gains import Gains


class Innovation(NamedTuple):
    """Observer correction terms at one sample (all 6-vectors)."""

    x1_tilde: ca.SX  #: :math:`\tilde x_1 = \hat x_1 - y` (m)
    eta: ca.SX       #: :math:`\eta` (m/s), correction of Eq. 8a
    zeta: ca.SX      #: :math:`\zeta` (m/s^2), correction of Eq. 8b
    deta: ca.SX      #: :math:`\partial\eta/\partial\tilde x_1` (1/s)


def innovation(x1_hat: ca.SX, y: ca.SX, pv: ParamView) -> Innovation:
    r"""Correction terms of Eq. 8 with the boundary-layer saturation of Eq. 16.

    :math:`\partial\eta/\partial\tilde x_1 = (k_1/\varepsilon_o)[|\tilde x_1| < \varepsilon_o]
    + \alpha_1` is the slope that the SMCSPO law (Eq. 15) needs.
    """
    x1t = x1_hat - y
    nu = sat(x1t / pv.eps_o)
    eta = pv.k1 * nu + pv.alpha1 * x1t
    zeta = pv.k2 * nu + pv.alpha2 * x1t
    deta = ca.if_else(ca.fabs(x1t) < pv.eps_o, pv.k1 / pv.eps_o, 0.0) + pv.alpha1
    return Innovation(x1t, eta, zeta, deta)


def psi_hat(x2_hat: ca.SX, x3_hat: ca.SX, alpha3: ca.SX) -> ca.SX:
    r"""Eq. 9: :math:`\hat\Psi = \alpha_3(-\hat x_3 + \alpha_3\hat x_2)` (m/s^2)."""
    return alpha3 * (-x3_hat + alpha3 * x2_hat)


def _exact_zoh(x: list, w: list, apply_a: Callable[[list], list], dt: float) -> list:
    """Exact ZOH step of :math:`\\dot x = A x + w` for nilpotent :math:`A` (:math:`A^3=0`)."""
    ax, aw = apply_a(x), apply_a(w)
    aax, aaw = apply_a(ax), apply_a(aw)
    return [xi + dt * axi + dt ** 2 / 2 * aaxi + dt * wi + dt ** 2 / 2 * awi + dt ** 3 / 6 * aawi
            for xi, axi, aaxi, wi, awi, aawi in zip(x, ax, aax, w, aw, aaw)]


def spo_update(xh: list, ubar: ca.SX, inn: Innovation, pv: ParamView, dt: float) -> list:
    r"""One sample of the SPO (Eq. 8) for states :math:`[\hat x_1, \hat x_2, \hat x_3]`."""
    a = pv.alpha3

    def apply_a(v: list) -> list:
        return [v[1], a ** 2 * v[1] - a * v[2], a ** 3 * v[1] - a ** 2 * v[2]]

    w = [-inn.eta, a * ubar - inn.zeta, a ** 2 * ubar]
    return _exact_zoh(xh, w, apply_a, dt)


def so_update(xh: list, ubar: ca.SX, inn: Innovation, pv: ParamView, dt: float) -> list:
    r"""One sample of the SO (Eq. 8a-b with :math:`\hat\Psi = 0`), states
    :math:`[\hat x_1, \hat x_2]`."""
    zero = ca.SX.zeros(N_LEGS)
    w = [-inn.eta, pv.alpha3 * ubar - inn.zeta]
    return _exact_zoh(xh, w, lambda v: [v[1], zero], dt)


#: A control law on observer estimates: ``law(xh, inn, psi_hat, r, pv) -> (ubar, extra)``,
#: ``extra`` a dict of additional 6-row diagnostics.
ObserverLaw = Callable[[list, Innovation, ca.SX, list, ParamView], tuple[ca.SX, dict]]


def observer_controller(name: str, gains: Gains, with_perturbation: bool, law: ObserverLaw,
                        diag_names: tuple[str, ...], predict: bool = False) -> DiscreteController:
    r"""Assemble an observer (SO or SPO) with a control law into a DiscreteController.

    State layout: ``[x1_hat(6), x2_hat(6), sigma_hat(6)]`` (SO) or ``[x1_hat(6), x2_hat(6),
    x3_hat(6), sigma_hat(6)]`` (SPO), SI units (m, m/s, m/s^1.5 for :math:`\hat x_3`;
    :math:`\hat\sigma` the direction of the nominal column, 1 expansion, 0 retraction,
    :func:`~stewart_dyn.control.decoupling.estimated_direction`). Initial state: the plant is
    assumed at rest at the first measurement, :math:`\hat x_1 = y_0`,
    :math:`\hat x_2 = \hat x_3 = 0` (:math:`\hat\Psi = 0`), :math:`\hat\sigma` from the
    reference's first rate. The direction follows :math:`\hat x_2`
    (:mod:`~stewart_dyn.control.decoupling`: its noise at rest is 0.09 mm/s, far below
    :math:`v_h`); with ``gravity_ff = 1`` the valve command carries the reference's holding
    force (Eq. 5) and :math:`\hat\Psi` estimates the rest of the perturbation.

    ``predict``: the one-step predictor for a stale sensor (the loop delay's ``"reading"``
    placement, :mod:`stewart_dyn.sim.loop_delay`): the reading :math:`y_{k-1}` arriving at
    instant :math:`k` belongs to :math:`k-1`; the state holds the estimate of instant
    :math:`k-1` and the decoupled input :math:`\bar u_{k-1}` applied over :math:`[k-1, k)`
    (``[..., ubar_held(6), sigma_hat(6)]``, :math:`\bar u` initially 0), and at :math:`k`

    .. math::

        \nu_{k-1} &= (\eta, \zeta)(\hat x_{1,k-1} - y_{k-1})
            \quad\text{(Eqs. 8, 16: the innovation of the reading at its own instant)}\\
        \hat x_k &= \Phi\,\hat x_{k-1} + \Gamma\,w(\bar u_{k-1}, \nu_{k-1})
            \quad\text{(the exact ZOH map above, the held input)}\\
        \bar u_k &= \mathrm{law}(\hat x_k, \nu_{k-1}, \hat\Psi(\hat x_k), r_k)

    i.e. the observer runs one sample behind the loop with the input the plant really had,
    and the law acts on its prediction of the present against the current reference
    :math:`r_k`, its innovation terms those of the latest reading. Since :math:`\hat x_k` is
    the no-delay observer's own update from :math:`k-1`, a run on the same plant trajectory
    gives the no-delay estimate at every instant (tests/test_loop_delay.py); the law
    differs from the no-delay one only in its innovation terms, one sample old.

    Available diagnostics: ``x1_tilde``, ``x2_hat``, ``psi_hat`` (SPO), ``ubar`` (the applied
    decoupled input), ``sigma_hat``, plus the law's extras.
    """
    n_states = 3 if with_perturbation else 2
    dt = gains.dt
    update = spo_update if with_perturbation else so_update

    def body(x, y, r, pv):
        parts = split(x, n_states + 1 + int(predict))
        xh, sigma_prev = parts[:n_states], parts[-1]
        inn = innovation(xh[0], y, pv)
        if predict:
            xh = update(xh, parts[n_states], inn, pv, dt)
        psi = psi_hat(xh[1], xh[2], pv.alpha3) if with_perturbation else ca.SX.zeros(N_LEGS)
        ref = split(r, len(REFERENCE_SIGNALS))
        ubar, extra = law(xh, inn, psi, ref, pv)
        sigma = estimated_direction(sigma_prev, xh[1], pv)
        u, ubar_app = valve_command(ubar, xh[1], sigma, pv, holding_force=ref[3])
        x_next = [*xh, ubar_app] if predict else update(xh, ubar_app, inn, pv, dt)
        diag = {"x1_tilde": inn.x1_tilde, "x2_hat": xh[1], "psi_hat": psi, "ubar": ubar_app,
                "sigma_hat": sigma, **extra}
        return ca.vertcat(*x_next, sigma), u, ca.vertcat(*[diag[n] for n in diag_names])

    def init_body(y0, r0, pv):
        return ca.vertcat(y0, ca.SX.zeros(N_LEGS * (n_states - 1 + int(predict))), reference_direction(r0))

    return make_controller(name, N_LEGS * (n_states + 1 + int(predict)), body, init_body,
                           gains.param_vector(), dt, diag_names, predicts=int(predict))


def _feedforward(xh, inn, psi, r, pv):
    r""":math:`\bar u = \ddot l_d/\alpha_3` (model-inverse feed-forward, no feedback)."""
    return r[2] / pv.alpha3, {}


def sliding_observer(gains: Gains, predict: bool = False) -> DiscreteController:
    """The SO (no perturbation state) with feed-forward command; diag
    ``("x1_tilde", "x2_hat", "ubar")``; ``predict``: for a stale reading
    (:func:`observer_controller`)."""
    return observer_controller("so", gains, False, _feedforward, ("x1_tilde", "x2_hat", "ubar"), predict)


def sliding_perturbation_observer(gains: Gains, predict: bool = False) -> DiscreteController:
    """The SPO of Eqs. 8-9 with feed-forward command; diag
    ``("x1_tilde", "x2_hat", "psi_hat", "ubar")``; ``predict``: for a stale reading
    (:func:`observer_controller`)."""
    return observer_controller("spo", gains, True, _feedforward,
                               ("x1_tilde", "x2_hat", "psi_hat", "ubar"), predict)
