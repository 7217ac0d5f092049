r"""Dead-band compensation of the valve command: the inverse of the lands' overlap.

A valve whose lands overlap by a fraction :math:`o` of the spool stroke
(:attr:`~stewart_dyn.hydraulics.ServoHydraulicCylinder.valve_overlap`) meters no flow
while :math:`|x_v| \le o`; with the spool following the command, :math:`x_v \approx
U_A/U_{max}`, that is a dead band of

.. math:: u_{db} = o\, U_{max}

in the command (V): the valve acts on :math:`\mathrm{db}(u) = \mathrm{sign}(u)\max(|u| - u_{db}, 0)`
(the flow is scaled so that full command is still full flow,
:func:`~stewart_dyn.hydraulics.servo.metering_openings`; that gain, :math:`1/(1 - o)`, is
the identified loop's, and it is not inverted here). The compensation adds the dead
band to the command, outside a small linear zone of half-width :math:`\delta` around zero:

.. math::

    u' = \mathrm{sat}_{u_{max}}\begin{cases}
        u + \mathrm{sign}(u)\, u_{db} & |u| \ge \delta \\
        u\,(\delta + u_{db})/\delta & |u| < \delta
    \end{cases}

so that :math:`\mathrm{db}(u') = u` for :math:`|u| \ge \delta` (while :math:`u'` is not
saturated): the controller sees the valve without its dead band. The linear zone keeps
:math:`u'` continuous through zero, so that a command that dithers around zero (sensor
noise, a controller at rest) does not chatter between :math:`\pm u_{db}`; inside it the
valve stays closed (:math:`|u'| < \delta + u_{db}` maps into the dead band for
:math:`|u| < \delta\,u_{db}/(\delta + u_{db})`). With :math:`u_{db} = 0` the command is
returned unchanged, bit for bit.

Every controller of :mod:`stewart_dyn.control` applies it to its valve command through the
parameter ``deadband_v`` (:math:`u_{db}`, V; :func:`~stewart_dyn.control.decoupling.valve_command`);
:func:`valve_deadband_v` gives the value of a valve, and
:meth:`~stewart_dyn.control.gains.Gains.with_valve_deadband` sets it in a design.
"""

from __future__ import annotations

from typing import Any

from ..hydraulics import ServoHydraulicCylinder
from ..hydraulics._ops import backend

#: :math:`\delta` (V): the linear zone's half-width, 1 % of the 10 V command range: above
#: the command noise of a controller at rest on the experiment plant's 20 um sensor noise
#: for the loop gains of Eq. 18 at lambda_d = 20 (a few 10 mV) and small against the
#: commands of the Fig. 6 motion (volts).
LINEAR_ZONE_V = 0.1


def valve_deadband_v(valve: ServoHydraulicCylinder) -> float:
    r""":math:`u_{db} = o\,U_{max}` (V): the command dead band of the valve's land overlap.

    >>> from stewart_dyn.hydraulics.valves import proportional_valve
    >>> round(valve_deadband_v(proportional_valve()), 6)
    0.3
    """
    return valve.command_dead_band


def dead_band(u: Any, u_db: Any) -> Any:
    r"""The valve's dead band on a command: :math:`\mathrm{sign}(u)\max(|u| - u_{db}, 0)` (V)."""
    ops = backend(u, u_db)
    return ops.fmax(u - u_db, 0.0) - ops.fmax(-u - u_db, 0.0)


def inverse_dead_band(u: Any, u_db: Any, u_max: Any, delta: float = LINEAR_ZONE_V) -> Any:
    r"""The compensated command :math:`u'` (V) of the module docstring.

    Parameters
    ----------
    u : float, ndarray or casadi SX/MX/DM
        Command (V), e.g. Eq. 5's, already saturated to :math:`\pm u_{max}`.
    u_db : same kinds, broadcastable
        Dead band :math:`u_{db} \ge 0` (V), e.g. :func:`valve_deadband_v`.
    u_max : same kinds
        Command limit (V).
    delta : float
        Half-width :math:`\delta > 0` (V) of the linear zone around zero.

    Returns
    -------
    same kind as ``u``
        :math:`u'`, saturated to :math:`\pm u_{max}`; CasADi in, CasADi out.

    Examples
    --------
    >>> import numpy as np
    >>> inverse_dead_band(np.array([-2.0, -0.05, 0.0, 0.05, 2.0, 9.9]), 0.3, 10.0).tolist()
    [-2.3, -0.2, 0.0, 0.2, 2.3, 10.0]
    """
    ops = backend(u, u_db, u_max)
    # u + u_db clip(u / delta, -1, 1): both cases of the module docstring in one expression,
    # whose derivative is 1 (u_db = 0) or 1 + u_db/delta inside the zone (linearisations)
    return ops.clip(u + u_db * ops.clip(u / delta, -1.0, 1.0), -u_max, u_max)


__all__ = ["LINEAR_ZONE_V", "dead_band", "inverse_dead_band", "valve_deadband_v"]
