r"""The drawn plant as runtime values: parameter states and the physics that reads them.

A plant of a Monte-Carlo set differs from the nominal experiment plant by per-leg valve,
friction and leakage parameters, a supply pressure and pump flow, a payload and a
disturbance profile. They are carried as :data:`N_PARAMETER_STATES` extra entries of the
plant state ``x`` (:func:`stewart_dyn.sim.plant.continuous_dynamics` with
``PlantConfig.spread``) whose time derivative is zero (the clock's is 1), so one compiled
rollout runs every plant: each trajectory of a batch is a different plant, set by its
initial state (:meth:`stewart_dyn.sim.simulate.ClosedLoop.initial_states`).

Layout of the parameter block (after ``[q, qd, cylinder states]``): the per-leg rows of
:data:`LEG_PARAMETERS` (six entries each, leg 1..6), then :data:`PLANT_PARAMETERS`.

Physics, per leg :math:`j` (the nominal model is :mod:`stewart_dyn.hydraulics.servo`):

* spool command :math:`\bar u_j = \mathrm{clip}(U_{A,j}/U_{max} + b_j, -1, 1)` with the null
  bias :math:`b_j`; spool drive :math:`\ddot x_v = \omega_v^2\,\mathrm{dz}(\bar u_j - x_v,
  h_j/2) - 2\zeta_v\omega_v\dot x_v` with the dead zone
  :math:`\mathrm{dz}(e, a) = e - \mathrm{clip}(e, -a, a)`: a play (hysteresis band of full
  width :math:`h_j`) between command and spool; the spool rate within the valve's slew
  limit (:func:`~stewart_dyn.hydraulics.servo.slew_limited`);
* land overlap :math:`o_j = \max(o + \Delta o_j, 0)` (the valve's ``valve_overlap`` plus the
  drawn deviation) in the metering openings
  (:func:`~stewart_dyn.hydraulics.servo.metering_openings`);
* orifice coefficient :math:`k_{q,j} K_v`, leakages :math:`g_j G`, :math:`c_j C_i`, friction
  levels :math:`f_{C,j} F_C, f_{C,j} F_S` and :math:`f_{v,j}\sigma`;
* supply pressure :math:`p_s` (one per plant) and a pump flow limit :math:`Q_p`: every
  supply-land flow is scaled by :math:`\phi = \min(1, Q_p/\sum_j Q_{s,j})` with
  :math:`Q_{s,j}` the flow leaving the supply port of valve :math:`j` (an instantaneous
  model of the pressure sag of a saturated pump);
* an external leg force :math:`F_j w_p(\tau)` (pulse of width :math:`T_p` from
  :math:`t_p`, smooth edges of :data:`EDGE` s), acting as :math:`J^T F` on the platform.

Payload: a point mass :math:`m(\tau) = m_a + m_s w_s(\tau)` at :math:`c` in the platform
frame (:math:`w_s` a smooth step at :math:`t_s`), position :math:`r = p + R(q)c`,
:math:`J_r = \partial r/\partial q`; virtual work adds

.. math::

    \Delta M = m J_r^T J_r, \qquad \Delta h = m J_r^T \dot J_r\dot q, \qquad
    \Delta G = -m J_r^T g

to Eq. 21's :math:`M_P, C_P\dot q, G_P` (:math:`m < 0` removes mass; the mass change
of the step carries no impulse). The controller sees none of this.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

from ..hydraulics import ServoHydraulicCylinder, end_stop_force, friction_force
from ..hydraulics._ops import backend
from ..hydraulics.servo import (
    MIN_VOLUME_FRACTION,
    N_HYDRAULIC_STATES,
    _bounded_rate,
    metering_openings,
    open_land_shapes,
    slew_limited,
)
from ..model.symbolic_rotations import euler_rotation

#: Per-leg parameter rows (six entries each): multipliers (-) of the nominal value,
#: except ``null_bias`` and ``hysteresis`` (fractions of the full spool command),
#: ``pulse_force`` (N, the disturbance pulse's leg force) and ``overlap`` (the land overlap's
#: deviation from the valve's ``valve_overlap``, a fraction of the spool stroke).
LEG_PARAMETERS: tuple[str, ...] = ("flow_gain", "null_bias", "hysteresis", "coulomb_friction",
                                   "viscous_friction", "valve_leakage", "internal_leakage",
                                   "pulse_force", "overlap")
#: Plant-wide parameters: supply pressure (Pa), pump flow limit (m^3/s), added payload mass
#: (kg) and its position in the platform frame (m), the payload step (kg, s), the force
#: pulse's start and width (s), and the plant clock (s, the only one with a derivative).
PLANT_PARAMETERS: tuple[str, ...] = ("supply_pressure", "pump_flow", "payload_mass", "payload_x",
                                     "payload_y", "payload_z", "step_mass", "step_time",
                                     "pulse_time", "pulse_width", "clock")
N_PARAMETER_STATES = 6 * len(LEG_PARAMETERS) + len(PLANT_PARAMETERS)
#: Pump flow that never limits (m^3/s): 250 times the six valves' rated flow.
UNLIMITED_FLOW = 1.0
#: An event time that never comes within a run (s).
NEVER = 1.0e6
#: Rise time of the smooth steps and pulse edges (s): 80 plant steps of the experiment plant.
EDGE = 0.02


def payload_reference(plat: Any) -> tuple[float, np.ndarray]:
    """Mass (kg) and centre of mass (m, platform frame) of the URDF's payload (the body
    fixed to the platform by ``cockpit_mount``)."""
    frame = plat.model.frames[plat.model.getFrameId("cockpit_mount")]
    inertia = frame.placement.act(frame.inertia)
    return float(inertia.mass), np.array(inertia.lever)


def parameter_index(name: str) -> slice | int:
    """Offset of ``name`` in the parameter block: a slice of 6 for a leg row, else an int."""
    if name in LEG_PARAMETERS:
        k = LEG_PARAMETERS.index(name)
        return slice(6 * k, 6 * k + 6)
    if name in PLANT_PARAMETERS:
        return 6 * len(LEG_PARAMETERS) + PLANT_PARAMETERS.index(name)
    raise KeyError(f"unknown plant parameter {name!r}; allowed: {LEG_PARAMETERS + PLANT_PARAMETERS}")


def nominal_parameters(hydraulics: ServoHydraulicCylinder, payload_com: np.ndarray,
                       t0: float = 0.0) -> np.ndarray:
    """The parameter block of the undrawn plant (``(N_PARAMETER_STATES,)``): multipliers 1,
    offsets 0, the nominal supply pressure, no flow limit, no added payload (located at
    ``payload_com``, m), no disturbance, clock ``t0`` (s)."""
    p = np.zeros(N_PARAMETER_STATES)
    for name in ("flow_gain", "coulomb_friction", "viscous_friction", "valve_leakage",
                 "internal_leakage"):
        p[parameter_index(name)] = 1.0
    values = dict(supply_pressure=hydraulics.supply_pressure, pump_flow=UNLIMITED_FLOW,
                  payload_x=payload_com[0], payload_y=payload_com[1], payload_z=payload_com[2],
                  step_time=NEVER, pulse_time=NEVER, pulse_width=EDGE, clock=t0)
    for name, value in values.items():
        p[parameter_index(name)] = value
    return p


def parameter_derivative() -> ca.DM:
    """Time derivative of the parameter block: 0, the clock 1."""
    d = np.zeros(N_PARAMETER_STATES)
    d[parameter_index("clock")] = 1.0
    return ca.DM(d)


def smooth_step(s: Any) -> Any:
    r""":math:`w = 3\sigma^2 - 2\sigma^3`, :math:`\sigma = \mathrm{clip}(s, 0, 1)` (C^1)."""
    sigma = ca.fmin(ca.fmax(s, 0.0), 1.0)
    return sigma * sigma * (3.0 - 2.0 * sigma)


def _row(par: Any, name: str) -> Any:
    return ca.reshape(par[parameter_index(name)], 1, 6)


def _namespace(params: ServoHydraulicCylinder, **rows: Any) -> Any:
    """``params``' fields and the derived values the servo functions read, some replaced
    by per-leg rows (a duck-typed stand-in for ``params``, hence typed ``Any``)."""
    ns = SimpleNamespace(**params.to_dict(), piston_area=params.piston_area,
                         annulus_area=params.annulus_area,
                         orifice_coefficient=params.orifice_coefficient)
    for key, value in rows.items():
        setattr(ns, key, value)
    return ns


def spread_hydraulics(params: ServoHydraulicCylinder, state: Any, u: Any, x_rel: Any, v: Any,
                      par: Any) -> tuple[Any, Any]:
    r"""Cylinder derivatives and rod forces of the six legs of a drawn plant (CasADi).

    Parameters
    ----------
    params : ServoHydraulicCylinder
        The nominal cylinder the multipliers apply to.
    state : casadi (24, 1)
        :math:`[x_v, \dot x_v, p_A, p_B]` per leg, leg-major.
    u, x_rel, v : casadi (6, 1)
        Valve commands (V), piston positions from mid-stroke (m) and velocities (m/s).
    par : casadi (N_PARAMETER_STATES, 1)
        The parameter block (module docstring).

    Returns
    -------
    state_dot : casadi (24, 1)
    rod_force : casadi (6, 1)
        :math:`U_P` (N), without the external pulse.
    """
    n = N_HYDRAULIC_STATES
    mat = ca.reshape(state, n, 6)
    xv, vv, p_a, p_b = (mat[i, :] for i in range(n))
    u, x, vel = (ca.reshape(a, 1, 6) for a in (u, x_rel, v))
    ps = par[parameter_index("supply_pressure")]
    p = _namespace(params, supply_pressure=ps,
                   orifice_coefficient=params.orifice_coefficient * _row(par, "flow_gain"),
                   valve_leakage=params.valve_leakage * _row(par, "valve_leakage"),
                   internal_leakage=params.internal_leakage * _row(par, "internal_leakage"),
                   coulomb_friction=params.coulomb_friction * _row(par, "coulomb_friction"),
                   static_friction=params.static_friction * _row(par, "coulomb_friction"),
                   viscous_friction=params.viscous_friction * _row(par, "viscous_friction"))
    w = p.valve_natural_frequency
    target = ca.fmin(ca.fmax(u / p.command_max + _row(par, "null_bias"), -1.0), 1.0)
    err, half = target - xv, 0.5 * _row(par, "hysteresis")
    ops = backend(xv)
    spool_rate, spool_acc = slew_limited(
        ops, vv, w * w * (err - ca.fmin(ca.fmax(err, -half), half)) - 2.0 * p.valve_damping * w * vv,
        p.valve_slew_rate)

    opening = ca.fmin(ca.fmax(xv, -1.0), 1.0)
    overlap = ca.fmax(params.valve_overlap + _row(par, "overlap"), 0.0)
    x_pos, x_neg = metering_openings(ops, xv, overlap)

    pt = p.tank_pressure
    shape_a, shape_b = open_land_shapes(ops, opening, p_a, p_b, ps, pt, p.laminar_pressure)

    def land(a: Any, shape: Any, dp: Any) -> Any:
        return p.orifice_coefficient * a * shape + p.valve_leakage * dp

    from_supply_a, from_supply_b = land(x_pos, shape_a, ps - p_a), land(x_neg, shape_b, ps - p_b)
    demand = ca.sum2(ca.fmax(from_supply_a, 0.0) + ca.fmax(from_supply_b, 0.0))
    phi = ca.fmin(1.0, par[parameter_index("pump_flow")] / ca.fmax(demand, 1e-12))
    q_int = p.internal_leakage * (p_a - p_b)
    q_a = phi * from_supply_a - land(x_neg, shape_a, p_a - pt) - q_int
    q_b = phi * from_supply_b - land(x_pos, shape_b, p_b - pt) + q_int
    stroke_half = 0.5 * p.stroke
    vol_a = ca.fmax(p.dead_volume_a + p.piston_area * (stroke_half + x), MIN_VOLUME_FRACTION * p.dead_volume_a)
    vol_b = ca.fmax(p.dead_volume_b + p.annulus_area * (stroke_half - x), MIN_VOLUME_FRACTION * p.dead_volume_b)
    dp_a = _bounded_rate(p, ops, p_a, q_a - p.piston_area * vel, vol_a)
    dp_b = _bounded_rate(p, ops, p_b, q_b + p.annulus_area * vel, vol_b)
    force = (p_a * p.piston_area - p_b * p.annulus_area - friction_force(p, vel)
             - end_stop_force(params, x, vel))
    zdot = ca.reshape(ca.vertcat(spool_rate, spool_acc, dp_a, dp_b), n * 6, 1)
    return zdot, ca.reshape(force, 6, 1)


def payload_function(gravity: np.ndarray) -> ca.Function:
    r"""``(q, qd, m, c) -> (dM, dh, dG)``: the terms a point mass ``m`` (kg) at ``c`` (m,
    platform frame) adds to Eq. 21 at the pose ``q`` and rates ``qd`` (module docstring);
    ``gravity`` (m/s^2) is the model's."""
    q, qd, m, c = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("m"), ca.SX.sym("c", 3)
    Jr = ca.jacobian(q[:3] + euler_rotation(q) @ c, q)
    jdot_qd = ca.jtimes(Jr @ qd, q, qd)
    return ca.Function("payload_terms", [q, qd, m, c],
                       [m * (Jr.T @ Jr), m * (Jr.T @ jdot_qd), -m * (Jr.T @ ca.DM(gravity))],
                       ["q", "qd", "m", "c"], ["dM", "dh", "dG"])


def payload_terms(gravity: np.ndarray, q: Any, qd: Any, par: Any) -> tuple[Any, Any, Any]:
    r"""``(dM, dh, dG)`` of the drawn payload (:func:`payload_function`) at the pose ``q``,
    rates ``qd`` and the plant clock of the parameter block ``par`` (its mass from
    :func:`disturbance`, its centre of mass from ``par``)."""
    first, last = parameter_index("payload_x"), parameter_index("payload_z")
    assert isinstance(first, int) and isinstance(last, int)      # plant parameters, not leg rows
    mass, _ = disturbance(par)
    return payload_function(gravity)(q, qd, mass, par[first:last + 1])


def disturbance(par: Any) -> tuple[Any, Any]:
    """Payload mass (kg) and external leg forces (N, (6, 1)) at the plant clock."""
    tau = par[parameter_index("clock")]
    mass = par[parameter_index("payload_mass")] + par[parameter_index("step_mass")] * smooth_step(
        (tau - par[parameter_index("step_time")]) / EDGE)
    t_p, width = par[parameter_index("pulse_time")], par[parameter_index("pulse_width")]
    pulse = smooth_step((tau - t_p) / EDGE) - smooth_step((tau - t_p - width) / EDGE)
    return mass, par[parameter_index("pulse_force")] * pulse


__all__ = ["LEG_PARAMETERS", "PLANT_PARAMETERS", "N_PARAMETER_STATES", "UNLIMITED_FLOW", "NEVER", "EDGE",
           "parameter_index", "nominal_parameters", "parameter_derivative", "smooth_step",
           "spread_hydraulics", "payload_function", "payload_terms", "disturbance"]
