r"""The direction of Eq. 23: one criterion for the plant, identification and the controller.

Eq. 23, :math:`M_A\ddot l + C_A\dot l + U_P = K_{SV}U_A`, and the nominal model of Eq. 25
have one set of parameters per direction, expansion and retraction (Table 1). Which set
applies is decided here, once, for every part of the project.

Physics of a valve-controlled asymmetric cylinder. A four-way valve whose spool is
displaced by :math:`x_v > 0` connects the supply to the piston chamber A and the annulus
chamber B to tank; :math:`x_v < 0` the reverse. The oil the valve meters enters one
chamber, and by continuity that chamber grows: :math:`Q_A = A_A\dot l` when expanding,
:math:`Q_B = -A_B\dot l` when retracting (compressibility aside). So the chamber the oil
enters, the area that turns flow into velocity and the pressure that holds the load are
those of the **direction of motion**: the velocity gain (flow per command over that
area) and the :math:`M_{TL}, C_{TL}` that signal compression measures while a cylinder
moves one way (Table 1) are the motion's; the force held at a command at rest is not
(:mod:`stewart_dyn.hydraulics.linear`). The sign of the
command is not the criterion: a leg that carries the platform's weight pushes at every
instant, so a force-like command is positive even while the leg retracts, and a
command-sign rule would never select retraction.

Two refinements make the rule well posed.

* Hysteresis :math:`v_h`. At rest the direction is not defined by the motion; a switch
  at :math:`\dot l = 0` would make the force jump with the sign of an arbitrarily small
  velocity (negative damping :math:`\Delta K_{SV}U_A/\Delta\dot l` without bound) and
  chatter. The direction therefore changes only once the motion has clearly reversed,
  :math:`|\dot l| > v_h`, and keeps its last value in between. The hysteresis rejects
  noise only in a rate signal whose noise is well below :math:`v_h`; it does not make a
  noisy signal usable (next item).
* Sampling. The spool follows the valve command, which a digital controller holds
  (zero-order hold) over its sample period; the metering edge in use, and with it the
  chamber fed, changes with the command, at the sample instants. The direction is
  therefore evaluated at the controller instants :math:`t_k` and held over
  :math:`[t_k, t_{k+1})`. Between samples the plant is then a smooth ODE and a result
  converges with the integration step (a per-integration-step latch does not: its
  switching instants move with the step).

Who calls :func:`motion_direction`:

* the simulation plant's flow-switched cylinder (:mod:`stewart_dyn.hydraulics.linear`;
  the default Eq. 26 has no direction), at :func:`stewart_dyn.sim.plant.control_period`,
  with the true leg rate :math:`\dot l(t_k)`;
* the controllers (:mod:`stewart_dyn.control.decoupling`), to choose the nominal column of
  Eqs. 4-5, with a rate signal whose noise is well below :math:`v_h`. The rule, with the
  experiment plant's sensor (:math:`\sigma_y` = 20 um at :math:`\Delta t` = 10 ms): the raw
  difference of the readings has the noise :math:`\sqrt2\sigma_y/\Delta t` = 2.83 mm/s,
  above :math:`v_h`, and switched the column 33-38 times per second per leg at rest, so no
  controller uses it. SMCSPO uses its observer's :math:`\hat x_2` (measured at rest:
  0.091 mm/s std, 22 times below :math:`v_h`); the SMC the reference rate plus its
  low-passed measured rate error (0.195 mm/s,
  :data:`~stewart_dyn.control.controllers.DIRECTION_FILTER_TIME`). Measured: no switch at
  rest for either;
* identification (:func:`stewart_dyn.identification.experiment.direction_fraction` and the
  test systems of :mod:`stewart_dyn.identification.testsystems`) to check that a test
  moved the cylinder in the direction it identifies.

The servo-hydraulic "experiment" plant needs no rule: its chamber flows and pressures
decide the direction physically.
"""

from __future__ import annotations

from typing import Any

from ._ops import backend

#: :math:`\sigma` of expansion (oil into the piston chamber) and retraction (annulus).
EXPANSION, RETRACTION = 1.0, 0.0
#: Default hysteresis :math:`v_h` (m/s): 2 mm/s, 1 % of the Fig. 6 peak leg rate
#: (0.19 m/s). It is below the 2.83 mm/s noise of a raw 100 Hz difference of readings
#: with 20 um noise: the controllers decide the direction from signals ten or more times
#: quieter (module docstring).
DEFAULT_HYSTERESIS = 2.0e-3


def motion_direction(previous: Any, velocity: Any, hysteresis: Any = DEFAULT_HYSTERESIS) -> Any:
    r"""The direction :math:`\sigma` (1 expansion, 0 retraction) after observing ``velocity``.

    .. math::

        \sigma^+ = \begin{cases} 1 & \dot l > v_h \\ 0 & \dot l < -v_h \\
                   \sigma & \text{otherwise} \end{cases}

    Parameters
    ----------
    previous : float, ndarray or casadi SX/MX/DM
        The direction before this sample (:data:`EXPANSION` or :data:`RETRACTION`).
    velocity : same kind and shape as ``previous``
        Leg extension rate :math:`\dot l` (m/s), true or estimated.
    hysteresis : float or casadi SX
        :math:`v_h` (m/s, >= 0); symbolic in the controllers (``pv.v_h``).

    Returns
    -------
    float, ndarray or casadi expression
        :math:`\sigma^+`, elementwise; CasADi in, CasADi out.

    Examples
    --------
    >>> import numpy as np
    >>> motion_direction(np.array([1.0, 1.0, 0.0]), np.array([-0.001, -0.003, 0.001]), 0.002).tolist()
    [1.0, 0.0, 0.0]
    """
    ops = backend(previous, velocity)
    return ops.where_nonneg(velocity - hysteresis, EXPANSION,
                            ops.where_nonneg(-velocity - hysteresis, RETRACTION, previous))


def initial_direction(velocity: Any) -> Any:
    r""":math:`\sigma_0`: expansion at rest or moving out, retraction when moving in."""
    return backend(velocity).where_nonneg(velocity, EXPANSION, RETRACTION)
