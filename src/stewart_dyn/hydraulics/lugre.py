r"""The seal friction as a LuGre model: a pre-sliding spring at rest instead of a regularised sign.

The default friction of :func:`~stewart_dyn.hydraulics.servo.friction_force` replaces
:math:`\mathrm{sign}(v)` by :math:`\tanh(v/v_\epsilon)`: at rest the seal is a damper of
:math:`F_S/v_\epsilon + \sigma` = 2.3e5 N s/m, a number set by the regularisation, which makes
the leg velocities the plant's stiffest mode (about -5.4e3 1/s on a leg's effective mass of
about 42 kg) and bounds the experiment plant's explicit step. A real seal at rest is elastic:
below break-away the rod moves by a pre-sliding displacement (tens of um for elastomer rod
seals) that returns when the force is removed. The LuGre model (C. Canudas de Wit, H. Olsson,
K. J. Astrom, P. Lischinsky, "A new model for control of systems with friction", IEEE Trans.
Autom. Control 40(3), 1995) describes it by the mean deflection :math:`z` (m) of the contact's
bristles, one state per leg:

.. math::

    \dot z = v - a(v)\,z,\qquad a(v) = \frac{\sigma_0 |v|}{g(v)},\qquad
    g(v) = F_C + (F_S - F_C)\,e^{-(v/v_S)^2},

    F_f = \sigma_0 z + \sigma_1(v)\,\dot z + \sigma\,v,\qquad
    \sigma_1(v) = \sigma_1 e^{-(v/v_S)^2}

with the Stribeck curve :math:`g` and the viscous :math:`\sigma` of
:class:`~stewart_dyn.hydraulics.ServoHydraulicCylinder` (so that steady sliding,
:math:`\dot z = 0`, gives :math:`F_f = g(v)\,\mathrm{sign}(v) + \sigma v`, the tanh model's
curve for :math:`|v| \gg v_\epsilon`), the bristle stiffness :math:`\sigma_0` (N/m) and their
damping :math:`\sigma_1` (N s/m), faded out with the sliding speed as Canudas de Wit et al.
suggest (Sect. II) so that it damps the pre-sliding motion and not the sliding. At rest a force
:math:`F < F_S` holds the rod at :math:`z = F/\sigma_0`.

The bristle equation is linear in :math:`z` for a frozen :math:`v`, with the rate
:math:`a(v)` (up to :math:`\sigma_0|v|/F_C`, 1.5e4 1/s at 0.3 m/s): the multirate plant
integrates that part exactly (:func:`~stewart_dyn.sim.integrators.etd_rk4_step`), the rest
explicitly; the friction at rest is then the bristle spring, a mode near
:math:`\sqrt{\sigma_0/m}` (600 rad/s), not a stiff one (the plant's fastest eigenvalues on
the PD runs of ``benchmarks/plant_speed.py``: 700-830 rad/s, against -5.4e3 1/s with tanh).

Measured (``benchmarks/step_bound.py --variant lugre``, 8 PD runs of 10 s and the Fig. 6
SMCSPO run against the LuGre plant at 0.05 ms single rate): 0.2, 0.25, 1/3, 0.5, 1 ms
deviate 1.1 / 2.1 / 3.4 / 16.9 / 45 um (Fig. 6 0.40 / 0.44 / 0.54 / 0.90 / 11 um): it keeps
the 5 um guard up to 1/3 ms, as the tanh model does (3.05 um), not beyond. It removes the
bound of the friction's slope at rest (with :math:`F_S = F_C`: 3.1 um at 1 ms, tanh 15 um),
not the one of the Stribeck curve's falling branch, which drives the oil-column modes into a
self-excited oscillation whose phase the step must follow (``PlantConfig.experiment``). Of 6th
order in that oscillation (``hydraulic_step="rk6"``: the bristles by Lawson's form of RK6,
:func:`~stewart_dyn.sim.exponential.lawson_rk_step`; ``--hydraulic-step rk6``): 0.83 / 2.5 / 4.0 /
10.6 um at 0.25 / 1/3 / 0.5 / 1 ms (Fig. 6 0.65 / 0.85 / 5.3 um, diverged at 1 ms): not beyond
1/3 ms either.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import validate
from ..core.exceptions import ConfigurationError
from ._ops import backend
from .parameters import ServoHydraulicCylinder


@dataclass(frozen=True)
class LuGreFriction:
    r"""The LuGre seal's pre-sliding parameters (module docstring); the Stribeck curve and the
    viscous coefficient are the cylinder's.

    Attributes
    ----------
    bristle_stiffness : float
        :math:`\sigma_0` (N/m), in (0, 1e10]. Default 1.5e7: the break-away force 450 N at a
        pre-sliding displacement :math:`F_S/\sigma_0` = 30 um, the tens of um of elastomer rod
        seals (an assumption, not identified on a rig).
    bristle_damping : float
        :math:`\sigma_1` (N s/m) at rest, in [0, 1e7]. Default 2.5e4 = :math:`\sqrt{\sigma_0 m}`
        for a leg's effective mass :math:`m` of about 42 kg: Canudas de Wit et al.'s choice
        (their :math:`\sigma_1 = \sqrt{\sigma_0 m}`, relative damping 0.5 of the pre-sliding mode).
    """

    bristle_stiffness: float = 1.5e7
    bristle_damping: float = 2.5e4

    def __post_init__(self) -> None:
        validate.positive(self.bristle_stiffness, "LuGreFriction.bristle_stiffness", "N/m", high=1e10,
                          error=ConfigurationError)
        validate.nonnegative(self.bristle_damping, "LuGreFriction.bristle_damping", "N s/m", high=1e7,
                             error=ConfigurationError)

    def presliding_displacement(self, params: ServoHydraulicCylinder) -> float:
        r""":math:`F_S/\sigma_0` (m): the deflection at which the seal breaks away."""
        return params.static_friction / self.bristle_stiffness


def stribeck_level(params: ServoHydraulicCylinder, v: Any) -> Any:
    r""":math:`g(v) = F_C + (F_S - F_C)e^{-(v/v_S)^2}` (N), the friction level of steady sliding at
    the velocity :math:`v` (m/s)."""
    ops = backend(v)
    return params.coulomb_friction + (params.static_friction - params.coulomb_friction) * ops.exp(
        -(v / params.stribeck_velocity) ** 2)


def bristle_decay(params: ServoHydraulicCylinder, lugre: LuGreFriction, v: Any) -> Any:
    r""":math:`a(v) = \sigma_0|v|/g(v)` (1/s): the rate at which the bristles relax at the
    velocity :math:`v` (m/s), 0 at rest."""
    ops = backend(v)
    return lugre.bristle_stiffness * ops.fabs(v) / stribeck_level(params, v)


def lugre_friction(params: ServoHydraulicCylinder, lugre: LuGreFriction, z: Any, v: Any) -> tuple[Any, Any]:
    r"""``(z_dot, F_f)``: the bristle rate :math:`\dot z = v - a(v)z` (m/s) and the friction
    force :math:`F_f = \sigma_0 z + \sigma_1 e^{-(v/v_S)^2}\dot z + \sigma v` (N, opposing
    :math:`v`) at the deflection ``z`` (m) and velocity ``v`` (m/s); numpy or CasADi."""
    ops = backend(z, v)
    z_dot = v - bristle_decay(params, lugre, v) * z
    damping = lugre.bristle_damping * ops.exp(-(v / params.stribeck_velocity) ** 2)
    return z_dot, lugre.bristle_stiffness * z + damping * z_dot + params.viscous_friction * v


def steady_deflection(params: ServoHydraulicCylinder, lugre: LuGreFriction, v: Any) -> Any:
    r""":math:`z = g(v)\,\mathrm{sign}(v)/\sigma_0` (m): the deflection of steady sliding at
    ``v`` (m/s, numpy), 0 at rest."""
    v = np.asarray(v, dtype=float)
    return np.sign(v) * stribeck_level(params, v) / lugre.bristle_stiffness


__all__ = ["LuGreFriction", "bristle_decay", "lugre_friction", "steady_deflection", "stribeck_level"]
