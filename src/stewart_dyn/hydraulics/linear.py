r"""The nominal (linear) cylinder: the paper's Eq. 26 per leg, and its flow-switched variant.

.. math::

    M_A \ddot l + C_A(\sigma)\,\dot l + U_P = K_{SV}\, U_A

:math:`U_P` is the force the rod exerts on the mechanism (N), :math:`U_A` the valve command
(V). With the inertia of the mechanism added this is, per leg, the paper's Eq. 26,
:math:`M_{eq}\ddot x + B_{eq}\dot x = K_{sv}u`, with :math:`M_{eq} = M_{TL}`,
:math:`B_{eq} = C_{TL}`: the model the paper simulated. It is the default (one
:math:`C_A`, no direction).

Why one :math:`K_{SV}`. The linearised flow equation of a critically centred valve feeding
the area :math:`A` (:math:`A_A` expanding, :math:`A_B` retracting) is
:math:`Q = K_q x_v - K_c p_L` with :math:`Q = A\dot l` (compressibility aside) and the rod
force :math:`U_P = A p_L`; eliminating :math:`p_L`,

.. math::

    U_P = \frac{A K_q}{K_c}\,x_v - \frac{A^2}{K_c}\,\dot l,

i.e. Eq. 23 with :math:`K_{SV} = A K_q/(K_c U_{max})` per volt and :math:`C_A = A^2/K_c`.
The ratio :math:`K_{SV}U/C_A = K_q x_v/A` is the no-load velocity (the valve's velocity
gain); :math:`K_{SV}` is the force held at a command at rest. At rest, the direction of
motion is undefined and the force held at a given command cannot depend on it: a model
that switches :math:`K_{SV}` with the direction makes the holding force step at every
reversal (by :math:`1 - A_B/A_A` = 33 % for the 63/36 mm cylinder). What does change with
the direction is the velocity gain: the orifice flow at the same opening feeds the area
of the motion's chamber against that chamber's load pressure, and the no-load velocity
retracting is :math:`\sqrt{A_B/A_A}` = 0.81 times the expanding one
(:func:`~stewart_dyn.hydraulics.steady_motion`). The flow-switched variant therefore
keeps :math:`K_{SV}` and switches the damping, :math:`C_A(\sigma) = C_A` expanding and
:math:`C_A/r` retracting with :math:`r` = ``retraction_velocity_ratio``: the holding force
is continuous through a reversal (it changes by :math:`(C_A/r - C_A)v_h`, under 1 N, at
the latch's :math:`|\dot l| = v_h`) and the no-load velocity :math:`K_{SV}U/C_A(\sigma)`
switches by the ratio :math:`r` of the valve's velocity gains. The direction is the one
criterion of :mod:`stewart_dyn.hydraulics.direction`, latched at the controller instants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..core.exceptions import ConfigurationError
from ._ops import backend
from .direction import DEFAULT_HYSTERESIS, motion_direction
from .operating import steady_motion
from .parameters import ServoHydraulicCylinder

#: :math:`C_A` (N s/m): the paper's :math:`B_{eq}` (Table 2) and the level of
#: :math:`C_{TL}` in Table 1.
DEFAULT_C_A = 2000.0


def _no_load_velocities(servo: ServoHydraulicCylinder) -> tuple[float, float]:
    """``(v_e, |v_r|)`` (m/s): the valve's no-load velocities at full opening, both ways."""
    return abs(steady_motion(servo, 1.0).velocity), abs(steady_motion(servo, -1.0).velocity)


_DEFAULT_SERVO = ServoHydraulicCylinder()
_DEFAULT_VELOCITIES = _no_load_velocities(_DEFAULT_SERVO)


@dataclass(frozen=True)
class NominalCylinder:
    r"""Parameters of Eq. 26 / Eq. 23 (SI units).

    Attributes
    ----------
    m_a : float
        Equivalent moving mass :math:`M_A` (kg) that is **not** already in the multibody
        model: the piston and rod bodies are URDF links, so this is the oil. The oil columns
        in the two chambers (0.68 kg + 0.46 kg at mid-stroke) move with a velocity that
        falls linearly from the piston to the end cap, i.e. an equivalent mass of one third
        of theirs (0.38 kg); with manifold passages and seals, 1.0 kg.
    c_a : float
        Equivalent viscous damping :math:`C_A` (N s/m) expanding (and in both directions
        for Eq. 26). 2000, the paper's :math:`B_{eq}` (Table 2) and the level of
        :math:`C_{TL}` in Table 1; the mechanism adds no viscous term at rest, so it is the
        total equivalent damping.
    k_sv : float
        Spool constant :math:`K_{SV}` (N/V), the force held per volt at rest, one value
        for both directions. The default makes the no-load velocity at full command
        :math:`K_{SV}U_{max}/C_A` that of the project's valve at full opening, 0.454 m/s
        (:func:`~stewart_dyn.hydraulics.steady_motion`, 21 MPa, 40 L/min at 7 MPa):
        :math:`K_{SV}` = 2000 x 0.454 / 10 = 90.9 N/V. Along the Fig. 6 reference the
        inverse dynamics (gravity 368 N per leg, :math:`C_A\dot l` up to 386 N, inertia)
        need at most 8.1 V of the 10 V.
    retraction_velocity_ratio : float
        :math:`r` (-): the no-load velocity retracting over that expanding at the same
        command, :math:`C_A(\sigma{=}0) = C_A/r`. 1 (default): Eq. 26, no direction, no
        latch. The valve's ratio, about :math:`\sqrt{A_B/A_A}` = 0.81
        (:meth:`from_servo` with ``flow_switching=True``), gives the flow-switched variant
        (module docstring).
    command_max : float
        The valve amplifier saturates the command at :math:`\pm` this (V). 10.
    direction_hysteresis : float
        :math:`v_h` (m/s) of :func:`~stewart_dyn.hydraulics.direction.motion_direction`
        (flow-switched variant only): the direction becomes expansion when
        :math:`\dot l > v_h`, retraction when :math:`\dot l < -v_h`, and keeps its last
        value in between. 2 mm/s.

    Notes
    -----
    The servo-hydraulic model (:mod:`stewart_dyn.hydraulics.servo`) holds a load with a
    small spool opening (its pressure gain is high), while Eq. 26 with :math:`C_A` = 2000
    N s/m needs :math:`F/K_{SV}` (4 V for the 368 N of gravity): the linear model matches
    the valve's velocity gain and the paper's damping, not its pressure gain.
    """

    m_a: float = 1.0
    c_a: float = DEFAULT_C_A
    k_sv: float = DEFAULT_C_A * _DEFAULT_VELOCITIES[0] / _DEFAULT_SERVO.command_max
    retraction_velocity_ratio: float = 1.0
    command_max: float = _DEFAULT_SERVO.command_max
    direction_hysteresis: float = DEFAULT_HYSTERESIS

    def __post_init__(self) -> None:
        for name in ("m_a", "c_a", "k_sv", "retraction_velocity_ratio", "command_max",
                     "direction_hysteresis"):
            value = getattr(self, name)
            positive = name not in ("m_a", "c_a", "direction_hysteresis")
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and math.isfinite(value) and (value > 0 if positive else value >= 0))
            if not ok:
                raise ConfigurationError(f"nominal cylinder: field '{name}' = {value!r} must be "
                                         f"a finite number {'> 0' if positive else '>= 0'}")

    @property
    def switches(self) -> bool:
        """Whether the damping (velocity gain) depends on the direction (a latch is needed)."""
        return self.retraction_velocity_ratio != 1.0

    @property
    def k_sv_expansion(self) -> float:
        """:math:`K_{SV}` (N/V) expanding: ``k_sv`` (the force per volt does not switch)."""
        return self.k_sv

    @property
    def k_sv_retraction(self) -> float:
        """:math:`K_{SV}` (N/V) retracting: ``k_sv`` (the force per volt does not switch)."""
        return self.k_sv

    @property
    def c_a_expansion(self) -> float:
        """:math:`C_A(\\sigma{=}1)` (N s/m): ``c_a``."""
        return self.c_a

    @property
    def c_a_retraction(self) -> float:
        """:math:`C_A(\\sigma{=}0) = C_A/r` (N s/m)."""
        return self.c_a / self.retraction_velocity_ratio

    def no_load_velocity(self, u_cmd: float, direction: float = 1.0) -> float:
        r""":math:`K_{SV}\,\mathrm{sat}(U_A)/C_A(\sigma)` (m/s): the steady rate at zero rod
        force (no inertia) for the command ``u_cmd`` (V) in ``direction`` (1 or 0)."""
        u = min(max(u_cmd, -self.command_max), self.command_max)
        c = self.c_a_expansion if direction > 0.5 else self.c_a_retraction
        return self.k_sv * u / c

    @classmethod
    def from_servo(cls, servo: ServoHydraulicCylinder, m_a: float = 1.0, c_a: float = DEFAULT_C_A,
                   basis: str = "velocity", flow_switching: bool = False) -> "NominalCylinder":
        r"""The nominal cylinder matched to the servo-hydraulic model ``servo``.

        Parameters
        ----------
        basis : {"velocity", "stall"}
            ``"velocity"`` (default): the same no-load velocity at full command expanding,
            :math:`K_{SV} = C_A v_e / U_{max}` with :math:`v_e` from
            :func:`~stewart_dyn.hydraulics.steady_motion` at full opening (90.9 N/V at the
            defaults). ``"stall"``: the same stall force per volt expanding,
            :math:`K_{SV} = p_s A_A / U_{max}` (6546 N/V; its no-load velocity at 10 V
            with :math:`C_A` = 2000 N s/m is an unphysical 33 m/s).
        flow_switching : bool
            ``True``: :math:`r = v_r/v_e` from the same steady motions (0.81 at the
            defaults), the flow-switched variant; ``False``: Eq. 26 (:math:`r` = 1).
        """
        velocities = _no_load_velocities(servo)
        if basis == "stall":
            k_sv = servo.supply_pressure * servo.piston_area / servo.command_max
        elif basis == "velocity":
            k_sv = c_a * velocities[0] / servo.command_max
        else:
            raise ConfigurationError(f"nominal cylinder: basis = {basis!r}; allowed values "
                                     "are 'stall' and 'velocity'")
        ratio = velocities[1] / velocities[0] if flow_switching else 1.0
        return cls(m_a=m_a, c_a=c_a, k_sv=k_sv, retraction_velocity_ratio=ratio,
                   command_max=servo.command_max)


def nominal_force(cyl: NominalCylinder, u_cmd: Any, ldot: Any, direction: Any = 1.0) -> Any:
    r"""Rod force of Eq. 26 / 23 without the inertia term (N).

    .. math::

        U_P + M_A \ddot l = K_{SV}\,\mathrm{sat}(U_A) - C_A(\sigma)\,\dot l,
        \qquad C_A(\sigma) = \sigma C_A + (1 - \sigma)\,C_A/r

    with :math:`\mathrm{sat}` the clip to :math:`\pm U_{max}` and :math:`\sigma` the
    cylinder's direction (1 expansion, 0 retraction), the state kept by
    :func:`next_direction` at the controller instants; with :math:`r = 1` (Eq. 26) the
    direction does not enter. The caller adds :math:`M_A` to the leg-space mass matrix
    (paper Eq. 24, :math:`M_T = \tilde M_P + M_A`).

    Parameters
    ----------
    cyl : NominalCylinder
        Parameters.
    u_cmd : float, ndarray or casadi SX/MX/DM
        Valve command :math:`U_A` (V), e.g. one entry per leg.
    ldot : same kind and shape as ``u_cmd``
        Leg extension rate :math:`\dot l` (m/s).
    direction : same kind and shape as ``u_cmd``, or 1.0
        :math:`\sigma` (1 expansion, 0 retraction; values in between blend).

    Returns
    -------
    float, ndarray or casadi expression
        :math:`K_{SV} U_A - C_A(\sigma)\dot l` (N), elementwise; CasADi in, CasADi out.
    """
    ops = backend(u_cmd, ldot, direction)
    u = ops.clip(u_cmd, -cyl.command_max, cyl.command_max)
    if not cyl.switches:
        return cyl.k_sv * u - cyl.c_a * ldot
    c_a = cyl.c_a_retraction + (cyl.c_a_expansion - cyl.c_a_retraction) * direction
    return cyl.k_sv * u - c_a * ldot


def next_direction(cyl: NominalCylinder, direction: Any, ldot: Any) -> Any:
    r"""The direction of :func:`nominal_force` after observing the leg rate ``ldot`` (m/s).

    :func:`~stewart_dyn.hydraulics.direction.motion_direction` with this cylinder's
    hysteresis ``direction_hysteresis``.
    """
    return motion_direction(direction, ldot, cyl.direction_hysteresis)
