r"""The nominal (linear) cylinder of the paper's Eq. 23.

.. math::

    M_A \ddot l + C_A \dot l + U_P = K_{SV}(\sigma)\, U_A

:math:`U_P` is the force the rod exerts on the mechanism (N), :math:`U_A` the valve command
(V). The spool constant depends on the cylinder's direction :math:`\sigma`:
:math:`K_{SV} = K_{SV,e}` in expansion (oil into the piston chamber) and :math:`K_{SV,r}`
in retraction (oil into the annulus). The direction is the one criterion of
:mod:`stewart_dyn.hydraulics.direction`: that of the motion, with hysteresis, evaluated at
the controller instants. Both spool constants give zero force at :math:`U_A = 0`. Per
leg, with the inertia of the mechanism added, this is the model of the paper's Eq. 26 with
:math:`M_{eq} = M_{TL}`, :math:`B_{eq} = C_{TL}`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..exceptions import ConfigurationError
from ._ops import backend
from .direction import DEFAULT_HYSTERESIS, motion_direction
from .operating import steady_motion
from .parameters import ServoHydraulicCylinder


def _stall_force_per_volt(servo: ServoHydraulicCylinder) -> tuple[float, float]:
    """``(p_s A_A, p_s A_B) / U_max`` (N/V): expansion and retraction spool constants."""
    per_volt = servo.supply_pressure / servo.command_max
    return per_volt * servo.piston_area, per_volt * servo.annulus_area


_DEFAULT_SERVO = ServoHydraulicCylinder()
_DEFAULT_K_SV = _stall_force_per_volt(_DEFAULT_SERVO)


@dataclass(frozen=True)
class NominalCylinder:
    r"""Parameters of Eq. 23 (SI units).

    Attributes
    ----------
    m_a : float
        Equivalent moving mass :math:`M_A` (kg) that is **not** already in the multibody
        model: the piston and rod bodies are URDF links, so this is the oil. The oil columns
        in the two chambers (0.68 kg + 0.46 kg at mid-stroke) move with a velocity that
        falls linearly from the piston to the end cap, i.e. an equivalent mass of one third
        of theirs (0.38 kg); with manifold passages and seals, 1.0 kg.
    c_a : float
        Equivalent viscous damping :math:`C_A` (N s/m). 2000, the paper's
        :math:`B_{eq}` (Table 2) and the level of :math:`C_{TL}` in Table 1; the mechanism
        adds no viscous term at rest, so it is the total equivalent damping.
    k_sv_expansion : float
        Spool constant for :math:`U_A \ge 0` (N/V): the piston-side stall force at supply
        pressure per volt of full command, :math:`p_s A_A / U_{max}` = 21 MPa x 3.117e-3 m²
        / 10 V = 6546 N/V.
    k_sv_retraction : float
        Spool constant for :math:`U_A < 0` (N/V): :math:`p_s A_B / U_{max}` = 4409 N/V, so
        that :math:`K_{SV,r}/K_{SV,e} = A_B/A_A = 1 - (36/63)^2 = 0.673` (the paper's
        Table 1 implies about 2/3).
    command_max : float
        The valve amplifier saturates the command at :math:`\pm` this (V). 10.
    direction_hysteresis : float
        :math:`v_h` (m/s) of :func:`~stewart_dyn.hydraulics.direction.motion_direction`:
        the direction becomes expansion when :math:`\dot l > v_h`, retraction when
        :math:`\dot l < -v_h`, and keeps its last value in between. 2 mm/s.

    Notes
    -----
    Eq. 23 is a force source with damping; the servo-hydraulic model
    (:mod:`stewart_dyn.hydraulics.servo`) behaves as a flow (velocity) source. With these
    defaults both give the same stall force per volt, but the steady no-load velocity
    :math:`K_{SV} U_A / C_A` of Eq. 23 (33 m/s at 10 V) is 72 times the hydraulic one
    (0.45 m/s at full opening, :func:`stewart_dyn.hydraulics.steady_motion`): controller
    gains tuned on one plant do not carry over to the other unchanged.
    :meth:`from_servo` with ``basis="velocity"`` matches the velocity instead.
    """

    m_a: float = 1.0
    c_a: float = 2000.0
    k_sv_expansion: float = _DEFAULT_K_SV[0]
    k_sv_retraction: float = _DEFAULT_K_SV[1]
    command_max: float = _DEFAULT_SERVO.command_max
    direction_hysteresis: float = DEFAULT_HYSTERESIS

    def __post_init__(self) -> None:
        for name in ("m_a", "c_a", "k_sv_expansion", "k_sv_retraction", "command_max",
                     "direction_hysteresis"):
            value = getattr(self, name)
            positive = name not in ("m_a", "c_a")
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and math.isfinite(value) and (value > 0 if positive else value >= 0))
            if not ok:
                raise ConfigurationError(f"nominal cylinder: field '{name}' = {value!r} must be "
                                         f"a finite number {'> 0' if positive else '>= 0'}")

    @classmethod
    def from_servo(cls, servo: ServoHydraulicCylinder, m_a: float = 1.0, c_a: float = 2000.0,
                   basis: str = "stall") -> "NominalCylinder":
        r"""The nominal cylinder matched to the servo-hydraulic model ``servo``.

        Parameters
        ----------
        basis : {"stall", "velocity"}
            ``"stall"`` (the defaults): the same stall force per volt,
            :math:`K_{SV,e} = p_s A_A / U_{max}`, :math:`K_{SV,r} = p_s A_B / U_{max}`.
            ``"velocity"``: the same steady no-load velocity at full command,
            :math:`K_{SV} = C_A |v_0| / U_{max}` with :math:`v_0` from
            :func:`~stewart_dyn.hydraulics.steady_motion` at full opening (90.9 and
            73.8 N/V at the defaults; their ratio, about :math:`\sqrt{A_B/A_A}`, is 0.81).
            Eq. 23 cannot match both: choose what the study needs.
        """
        if basis == "stall":
            k_e, k_r = _stall_force_per_volt(servo)
        elif basis == "velocity":
            k_e, k_r = (c_a * abs(steady_motion(servo, spool).velocity) / servo.command_max
                        for spool in (1.0, -1.0))
        else:
            raise ConfigurationError(f"nominal cylinder: basis = {basis!r}; allowed values "
                                     "are 'stall' and 'velocity'")
        return cls(m_a=m_a, c_a=c_a, k_sv_expansion=k_e, k_sv_retraction=k_r,
                   command_max=servo.command_max)


def nominal_force(cyl: NominalCylinder, u_cmd: Any, ldot: Any, direction: Any) -> Any:
    r"""Rod force of Eq. 23 without the inertia term (N).

    .. math::

        U_P + M_A \ddot l = K_{SV}(\sigma)\,\mathrm{sat}(U_A) - C_A \dot l,
        \qquad K_{SV}(\sigma) = \sigma K_{SV,e} + (1 - \sigma) K_{SV,r}

    with :math:`\mathrm{sat}` the clip to :math:`\pm U_{max}` and :math:`\sigma` the
    cylinder's direction (1 expansion, 0 retraction), the state kept by
    :func:`next_direction` at the controller instants (the physics of that choice:
    :mod:`stewart_dyn.hydraulics.direction`). The caller adds :math:`M_A` to the
    leg-space mass matrix (paper Eq. 24, :math:`M_T = \tilde M_P + M_A`).

    Parameters
    ----------
    cyl : NominalCylinder
        Parameters.
    u_cmd : float, ndarray or casadi SX/MX/DM
        Valve command :math:`U_A` (V), e.g. one entry per leg.
    ldot : same kind and shape as ``u_cmd``
        Leg extension rate :math:`\dot l` (m/s).
    direction : same kind and shape as ``u_cmd``
        :math:`\sigma` (1 expansion, 0 retraction; values in between blend).

    Returns
    -------
    float, ndarray or casadi expression
        :math:`K_{SV} U_A - C_A \dot l` (N), elementwise; CasADi in, CasADi out.
    """
    ops = backend(u_cmd, ldot, direction)
    u = ops.clip(u_cmd, -cyl.command_max, cyl.command_max)
    k_sv = cyl.k_sv_retraction + (cyl.k_sv_expansion - cyl.k_sv_retraction) * direction
    return k_sv * u - cyl.c_a * ldot


def next_direction(cyl: NominalCylinder, direction: Any, ldot: Any) -> Any:
    r"""The direction of :func:`nominal_force` after observing the leg rate ``ldot`` (m/s).

    :func:`~stewart_dyn.hydraulics.direction.motion_direction` with this cylinder's
    hysteresis ``direction_hysteresis``.
    """
    return motion_direction(direction, ldot, cyl.direction_hysteresis)
