r"""The decoupling transformation of Eqs. 4-5: from :math:`\bar u` to the valve command.

For the nominal leg model of Eq. 25, :math:`M_{TL}\ddot l + C_{TL}\dot l + F = K_{SV} U_A`,
the nominal drift and input gain of Eq. 1 are :math:`f = -C_{TL}\dot l / M_{TL}` and
:math:`b = K_{SV}/M_{TL}`. Eq. 4, :math:`f(\hat x) + b\,U_A = \alpha_3 \bar u`, evaluated at the
estimated velocity :math:`\hat x_2`, gives Eq. 5 per leg

.. math::

    U_A = \frac{M_{TL,d}\,\alpha_3\,\bar u + C_{TL,d}\,\hat x_2}{K_{SV,d}},

so that the leg obeys Eq. 6, :math:`\ddot x_1 = \alpha_3 \bar u + \Psi`, with everything the
nominal model misses (the load :math:`F`, model errors, and
:math:`C_{TL}(\hat x_2 - x_2)/M_{TL}`) lumped into the perturbation :math:`\Psi` (Eq. 2).

Direction choice. The column ``d`` of the nominal tables (expansion or retraction, Table 1)
is the cylinder's direction by the one criterion of the project,
:func:`~stewart_dyn.hydraulics.direction.motion_direction`: the direction of motion, with
hysteresis :math:`v_h`, evaluated at the sample instant. The controller sees only
positions, so it applies the criterion to its velocity estimate :math:`\hat x_2`
(:func:`estimated_direction`) and keeps :math:`\hat\sigma` as a state; the simulation plant
applies it to the true :math:`\dot l` at the same instants.

Saturation. :math:`U_A` is clipped to :math:`\pm u_{max}`; the observers are driven by the
*applied* decoupled input
:math:`\bar u_{app} = (K_{SV,d} U_{A,sat} - C_{TL,d}\hat x_2)/(M_{TL,d}\alpha_3)`, so that valve
saturation is not mistaken for a perturbation (no observer wind-up).
"""

from __future__ import annotations

import casadi as ca

from ..hydraulics.direction import initial_direction, motion_direction
from .base import ParamView
from .deadband import inverse_dead_band


def estimated_direction(sigma_prev: ca.SX, x2_hat: ca.SX, pv: ParamView) -> ca.SX:
    r""":math:`\hat\sigma_k` from :math:`\hat\sigma_{k-1}` and :math:`\hat x_{2,k}` (m/s):
    :func:`~stewart_dyn.hydraulics.direction.motion_direction` with hysteresis ``pv.v_h``."""
    return motion_direction(sigma_prev, x2_hat, pv.v_h)


def reference_direction(r0: ca.SX) -> ca.SX:
    r""":math:`\hat\sigma_0` of a run that starts moving with the reference
    :math:`r_0 = [l_d, \dot l_d, \ddot l_d]` (expansion at rest)."""
    return initial_direction(r0[6:12])


def valve_command(ubar: ca.SX, x2_hat: ca.SX, sigma: ca.SX, pv: ParamView) -> tuple[ca.SX, ca.SX]:
    r"""Eq. 5 per leg with the nominal column of the direction ``sigma`` and saturation.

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
        Parameters (``alpha3``, ``u_max``, ``m_tl``, ``c_tl``, ``k_sv``).

    Returns
    -------
    u : SX, shape (6,)
        Saturated valve command :math:`U_A` (V).
    ubar_applied : SX, shape (6,)
        The decoupled input that ``u`` actually realises on the nominal model.
    """
    (m_e, m_r), (c_e, c_r), (k_e, k_r) = pv.m_tl, pv.c_tl, pv.k_sv
    a3 = pv.alpha3
    expand = sigma > 0.5
    m = ca.if_else(expand, m_e, m_r)
    c = ca.if_else(expand, c_e, c_r)
    k = ca.if_else(expand, k_e, k_r)
    u_raw = (m * a3 * ubar + c * x2_hat) / k
    u = ca.fmin(ca.fmax(u_raw, -pv.u_max), pv.u_max)
    ubar_applied = (k * u - c * x2_hat) / (m * a3)
    return inverse_dead_band(u, pv.deadband_v, pv.u_max), ubar_applied   # control.deadband (0 V: u)
