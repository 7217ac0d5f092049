r"""The decoupling transformation of Eqs. 4-5: from :math:`\bar u` to the valve command.

For the nominal leg model of Eq. 25, :math:`M_{TL}\ddot l + C_{TL}\dot l + F = K_{SV} U_A`,
the nominal drift and input gain of Eq. 1 are :math:`f = -C_{TL}\dot l / M_{TL}` and
:math:`b = K_{SV}/M_{TL}`. Eq. 4, :math:`f(\hat x) + b\,U_A = \alpha_3 \bar u`, evaluated at the
estimated velocity :math:`\hat x_2`, gives Eq. 5 per leg

.. math::

    U_A = \frac{M_{TL,d}\,\alpha_3\,\bar u + C_{TL,d}\,\hat x_2 + g_{ff}\,f_g}{K_{SV,d}},

so that the leg obeys Eq. 6, :math:`\ddot x_1 = \alpha_3 \bar u + \Psi`, with everything the
nominal model misses (the load :math:`F`, model errors, and
:math:`C_{TL}(\hat x_2 - x_2)/M_{TL}`) lumped into the perturbation :math:`\Psi` (Eq. 2).

Gravity feed-forward (:math:`g_{ff}` = ``pv.gravity_ff``, 0 or 1). The paper's Eq. 5 has
no load term (:math:`g_{ff} = 0`): the platform's weight is part of :math:`\Psi`, which the
SPO estimates and Eq. 15 compensates, while the SMC of Eq. 27 can only fight it with its
boundary-layer gain, a static error :math:`e = -F/(M_{TL}\lambda_d^2)` on a force-driven
cylinder (Eq. 23, the simulation plant, :math:`\lambda_d` = 20 rad/s: predicted -9.1 to
-9.3 mm per leg, measured -9.4 to -9.6 mm over the Fig. 6 motion).
With :math:`g_{ff} = 1` the load term of the nominal model is its gravity part, the rod
forces :math:`f_g = J^{-T}G_P(q_d)` (N) that hold the platform at the reference pose
(the fourth 6-vector of ``r``), and :math:`\Psi` keeps only the rest of the load. A
valve-driven cylinder (the experiment plant) is no force source: its chamber pressures hold
the weight at a centred spool and the valve-cylinder integrates a steady command, so there
:math:`f_g/K_{SV}` drives the legs until the feedback cancels it, the mirror offset
:math:`+F/(M_{TL}\lambda_d^2)` (measured +9.6 to +9.9 mm); the evaluation feeds gravity
forward only where the cylinders are force sources
(:meth:`stewart_dyn.studies.evaluation.Run.feeds_gravity_forward`).

Direction choice. The column ``d`` of the nominal tables (expansion or retraction, Table 1)
is the cylinder's direction by the one criterion of the project,
:func:`~stewart_dyn.hydraulics.direction.motion_direction`: the direction of motion, with
hysteresis :math:`v_h` (2 mm/s), evaluated at the sample instant; the simulation plant
applies it to the true :math:`\dot l`. The controller sees only noisy positions, so it
applies the criterion (:func:`estimated_direction`, :math:`\hat\sigma` kept as a state) to a
rate signal whose noise is far below :math:`v_h`; the hysteresis alone does not reject
noise that is comparable with it. The raw backward difference of a reading with noise
:math:`\sigma_y` has the noise :math:`\sqrt2\,\sigma_y/\Delta t` = 2.83 mm/s
(20 um, 100 Hz: the experiment plant), above :math:`v_h`, and the direction so estimated
switched 33-38 times per second per leg at rest. So:

* SMCSPO (and the SO/SPO) use the observer's :math:`\hat x_2`: at rest on the experiment
  plant its noise is 0.091 mm/s std (0.057 mm/s about the true rate, peak 0.31 mm/s over
  5 s), 22 times below :math:`v_h`; measured no switch at rest.
* SMC uses the reference rate :math:`\dot l_d` (noise-free, reversals on time) plus the
  measured rate error low-passed over :math:`\tau_d` = 0.1 s
  (:data:`~stewart_dyn.control.controllers.DIRECTION_FILTER_TIME`): noise
  :math:`(1-a)\sqrt{2/(1+a)}\,\sigma_y/\Delta t` = 0.195 mm/s (:math:`a = e^{-\Delta t/\tau_d}`),
  ten times below :math:`v_h`. Neither part alone does: the SMC's 20 ms velocity filter
  leaves 0.88 mm/s (a threshold at 2.3 sigma), a filtered rate alone reverses
  :math:`\tau_d` late, and the reference rate alone misses motion without the
  reference: the bare Eq. 27 on the simulation plant sank in retraction at 4 mm/s for 5 s
  of a hold while its column stayed at expansion.

Saturation. :math:`U_A` is clipped to :math:`\pm u_{max}`; the observers are driven by the
*applied* decoupled input
:math:`\bar u_{app} = (K_{SV,d} U_{A,sat} - C_{TL,d}\hat x_2 - g_{ff}f_g)/(M_{TL,d}\alpha_3)`, so that valve
saturation is not mistaken for a perturbation (no observer wind-up).
"""

from __future__ import annotations

import casadi as ca

from ..hydraulics.direction import initial_direction, motion_direction
from .base import REFERENCE_SIGNALS, ParamView, split
from .deadband import inverse_dead_band


def estimated_direction(sigma_prev: ca.SX, rate: ca.SX, pv: ParamView) -> ca.SX:
    r""":math:`\hat\sigma_k` from :math:`\hat\sigma_{k-1}` and a leg-rate signal (m/s):
    :func:`~stewart_dyn.hydraulics.direction.motion_direction` with hysteresis ``pv.v_h``.

    ``rate`` must carry noise well below :math:`v_h` (module docstring): the observer's
    :math:`\hat x_2` (SMCSPO) or the reference rate :math:`\dot l_d` (SMC), never the raw
    difference of the readings."""
    return motion_direction(sigma_prev, rate, pv.v_h)


def reference_direction(r0: ca.SX) -> ca.SX:
    r""":math:`\hat\sigma_0` of a run that starts moving with the reference
    :math:`r_0 = [l_d, \dot l_d, \ddot l_d, f_g]` (expansion at rest)."""
    return initial_direction(split(r0, len(REFERENCE_SIGNALS))[1])


def valve_command(ubar: ca.SX, x2_hat: ca.SX, sigma: ca.SX, pv: ParamView,
                  holding_force: ca.SX | None = None) -> tuple[ca.SX, ca.SX]:
    r"""Eq. 5 per leg with the nominal column of the direction ``sigma``, the gravity
    feed-forward :math:`g_{ff} f_g` and saturation.

    Parameters
    ----------
    ubar : SX, shape (6,)
        Demanded decoupled input :math:`\bar u` (m s\ :sup:`-3/2`, i.e. such that
        :math:`\alpha_3 \bar u` is an acceleration in m/s\ :sup:`2`).
    x2_hat : SX, shape (6,)
        Velocity estimate :math:`\hat x_2` (m/s) used for the damping compensation.
    sigma : SX, shape (6,)
        Direction :math:`\hat\sigma` (1 expansion, 0 retraction), from
        :func:`estimated_direction`.
    pv : ParamView
        Parameters (``alpha3``, ``u_max``, ``gravity_ff``, ``m_tl``, ``c_tl``, ``k_sv``).
    holding_force : SX, shape (6,), optional
        :math:`f_g` (N), the reference's gravity holding force; ``None``: no load term.

    Returns
    -------
    u : SX, shape (6,)
        Saturated valve command :math:`U_A` (V).
    ubar_applied : SX, shape (6,)
        The decoupled input that ``u`` actually realises on the nominal model with its
        load term, :math:`(K_{SV,d}U_{A,sat} - C_{TL,d}\hat x_2 - g_{ff}f_g)/(M_{TL,d}\alpha_3)`.
    """
    (m_e, m_r), (c_e, c_r), (k_e, k_r) = pv.m_tl, pv.c_tl, pv.k_sv
    a3 = pv.alpha3
    expand = sigma > 0.5
    m = ca.if_else(expand, m_e, m_r)
    c = ca.if_else(expand, c_e, c_r)
    k = ca.if_else(expand, k_e, k_r)
    known = c * x2_hat if holding_force is None else c * x2_hat + pv.gravity_ff * holding_force
    u_raw = (m * a3 * ubar + known) / k
    u = ca.fmin(ca.fmax(u_raw, -pv.u_max), pv.u_max)
    ubar_applied = (k * u - known) / (m * a3)
    return inverse_dead_band(u, pv.deadband_v, pv.u_max), ubar_applied   # control.deadband (0 V: u)
