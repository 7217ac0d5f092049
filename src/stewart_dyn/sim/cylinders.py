r"""The plants' cylinder models behind one protocol: what the six cylinders add to the
multibody model, their states, how they start and what Eq. 23 cylinder stands for them.

:class:`~stewart_dyn.sim.plant_config.PlantConfig` holds one (:attr:`~stewart_dyn.sim.plant_config.PlantConfig.cylinders`):
:class:`NominalCylinders` (the simulation plant: the paper's Eq. 26 per leg, optionally its
flow-switched variant whose direction is latched at the controller instants) or
:class:`ValveCylinders` (the experiment plant: spool, orifices, chambers, friction, end
stops of :mod:`stewart_dyn.hydraulics.servo`). The plant
code asks the model, never the plant's kind.

With the leg-space terms of the mechanism (:math:`M\ddot q + h + G = J^T U_P`,
:math:`\dot l = J\dot q`) a model returns :math:`\ddot q`, its own state derivative and the
rod forces :math:`U_P` (N).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from ..hydraulics import (N_HYDRAULIC_STATES, NominalCylinder, ServoHydraulicCylinder, equilibrium_state,
                         hydraulic_derivatives, next_direction, nominal_force)
from ..hydraulics.direction import initial_direction
from ..hydraulics.lugre import LuGreFriction, bristle_decay, lugre_friction, steady_deflection
from ..model.symbolic import spd_solve

LEGS = tuple(f"leg{j + 1}" for j in range(6))


class CylinderModel(Protocol):
    """The six cylinders of a plant (SI units)."""

    @property
    def latches(self) -> bool:
        """Whether :meth:`latch` changes the state (decisions at the controller instants)."""
        ...

    #: Whether a loaded start changes :meth:`initial_states` (cylinder states that hold a
    #: force); if not, the plant does not compute the holding forces.
    holds_load: bool
    #: Whether the rod forces are a function of the cylinder states and the leg motion
    #: alone (not of the platform's acceleration), as a multirate step needs
    #: (:mod:`stewart_dyn.sim.multirate`).
    state_forces: bool

    @property
    def n_states(self) -> int:
        """Cylinder state entries after ``[q, qd]`` in the plant state."""
        ...

    def state_labels(self) -> tuple[str, ...]:
        """The name of each cylinder state entry."""
        ...

    def accelerations(self, mechanism: dict[str, Any], z: Any, u: Any, l_rel: Any) -> tuple[Any, Any, Any]:
        r"""``(qdd, zdot, U_P)`` (CasADi) from the mechanism's terms ``M, h, G, J, jd, ld``,
        the cylinder states ``z``, the commands ``u`` (V) and the piston positions from
        mid-stroke ``l_rel`` (m)."""
        ...

    def latch(self, z: Any, ld: Any) -> Any:
        """The cylinder states after a controller instant at leg rates ``ld`` (m/s)."""
        ...

    def initial_states(self, leg_rates: np.ndarray, hold_forces: np.ndarray) -> np.ndarray:
        """``(n, n_states)`` at the start: moving at ``leg_rates`` (m/s), holding the rod
        forces ``hold_forces`` (N; zeros for an unloaded start)."""
        ...

    def hold_command(self, hold_forces: np.ndarray) -> np.ndarray:
        """Valve commands (V) that hold the rod forces ``hold_forces`` (N) at rest."""
        ...

    def equivalent(self) -> NominalCylinder:
        """The Eq. 23 cylinder that stands for these cylinders (design, identification)."""
        ...


@dataclass(frozen=True)
class NominalCylinders:
    r"""Eq. 26 on every leg (:mod:`stewart_dyn.hydraulics.linear`):
    :math:`U_P = K_{SV}U_A - C_A\dot l - M_A\ddot l`, so that

    .. math:: (M + J^T M_A J)\ddot q = J^T(K_{SV}U_A - C_A\dot l - M_A\dot J\dot q) - h - G

    No cylinder state; with the flow-switched variant
    (:attr:`~stewart_dyn.hydraulics.NominalCylinder.switches`) :math:`C_A(\sigma)` and the
    direction :math:`\sigma` a state per leg latched at the controller instants.
    """

    cylinder: NominalCylinder
    holds_load = False          # Eq. 26's force is algebraic in the command
    state_forces = False        # -M_A ldd: the force depends on the acceleration

    @property
    def latches(self) -> bool:
        return self.cylinder.switches

    @property
    def n_states(self) -> int:
        return 6 if self.cylinder.switches else 0

    def state_labels(self) -> tuple[str, ...]:
        return tuple(f"sigma.{leg}" for leg in LEGS) if self.cylinder.switches else ()

    def accelerations(self, mechanism: dict[str, Any], z: Any, u: Any, l_rel: Any) -> tuple[Any, Any, Any]:
        M, h, G, J, jd, ld = (mechanism[k] for k in ("M", "h", "G", "J", "jd", "ld"))
        cyl = self.cylinder
        force = nominal_force(cyl, u, ld, z if cyl.switches else 1.0)
        qdd = spd_solve(M + cyl.m_a * J.T @ J, J.T @ (force - cyl.m_a * jd) - h - G)
        return qdd, ca.SX.zeros(self.n_states), force - cyl.m_a * (J @ qdd + jd)

    def latch(self, z: Any, ld: Any) -> Any:
        return next_direction(self.cylinder, z, ld)

    def initial_states(self, leg_rates: np.ndarray, hold_forces: np.ndarray) -> np.ndarray:
        if not self.cylinder.switches:
            return np.zeros((len(leg_rates), 0))
        return initial_direction(leg_rates)     # expansion at rest or moving out

    def hold_command(self, hold_forces: np.ndarray) -> np.ndarray:
        return hold_forces / self.cylinder.k_sv   # the force per volt at rest has no direction

    def equivalent(self) -> NominalCylinder:
        return self.cylinder


@dataclass(frozen=True)
class ValveCylinders:
    r"""Valve-driven cylinders (:func:`~stewart_dyn.hydraulics.hydraulic_derivatives`): four
    states per leg (spool, its rate, both chamber pressures), :math:`M\ddot q = J^T U_P - h - G`.
    With ``lugre`` the seal friction is the LuGre model of :mod:`stewart_dyn.hydraulics.lugre`
    and its bristle deflections ``z.leg1`` ... ``z.leg6`` (m) follow the 24 hydraulic states."""

    hydraulics: ServoHydraulicCylinder
    lugre: LuGreFriction | None = None
    holds_load = True           # chamber pressures that hold the load
    state_forces = True

    @property
    def latches(self) -> bool:
        return False

    @property
    def n_states(self) -> int:
        return 6 * N_HYDRAULIC_STATES + (6 if self.lugre is not None else 0)

    def state_labels(self) -> tuple[str, ...]:
        labels = tuple(f"{name}.{leg}" for leg in LEGS for name in ("xv", "xv_dot", "p_a", "p_b"))
        return labels + (tuple(f"z.{leg}" for leg in LEGS) if self.lugre is not None else ())

    def accelerations(self, mechanism: dict[str, Any], z: Any, u: Any, l_rel: Any) -> tuple[Any, Any, Any]:
        M, h, G, J, ld = (mechanism[k] for k in ("M", "h", "G", "J", "ld"))
        zdot, force = self.rates(z, u, l_rel, ld)
        return spd_solve(M, J.T @ force - h - G), zdot, force

    def rates(self, z: Any, u: Any, l_rel: Any, ld: Any) -> tuple[Any, Any]:
        """``(zdot, U_P)``: the cylinder states' rates and the rod forces (N) at the states
        ``z``, commands ``u`` (V), piston positions ``l_rel`` (m) and rates ``ld`` (m/s)."""
        if self.lugre is None:
            return hydraulic_derivatives(self.hydraulics, z, u, l_rel, ld)
        nh = 6 * N_HYDRAULIC_STATES
        hdot, force = hydraulic_derivatives(self.hydraulics, z[:nh], u, l_rel, ld, friction=False)
        bristle_rate, seal = lugre_friction(self.hydraulics, self.lugre, z[nh:], ld)
        return ca.vertcat(hdot, bristle_rate), force - seal

    def decay_rates(self, ld: Any) -> Any:
        r"""The rates :math:`c = -a(\dot l)` (1/s) of the bristle deflections (the last six
        states), whose rates are :math:`c\,z + \dot l` for frozen leg rates ``ld`` (m/s)
        (:func:`~stewart_dyn.hydraulics.lugre.bristle_decay`); needs ``lugre``."""
        if self.lugre is None:
            raise ValueError("decay_rates needs the LuGre seal friction (ValveCylinders.lugre)")
        return -bristle_decay(self.hydraulics, self.lugre, ld)

    def latch(self, z: Any, ld: Any) -> Any:
        return z

    def initial_states(self, leg_rates: np.ndarray, hold_forces: np.ndarray) -> np.ndarray:
        # one equilibrium per distinct force (a root search each; an unloaded start has one)
        forces, index = np.unique(np.asarray(hold_forces, dtype=float), return_inverse=True)
        states = equilibrium_state(self.hydraulics, forces).T          # (distinct, 4)
        x0 = states[index.reshape(np.shape(hold_forces))].reshape(len(hold_forces), -1)
        if self.lugre is None:
            return x0
        return np.hstack([x0, steady_deflection(self.hydraulics, self.lugre, leg_rates)])

    def hold_command(self, hold_forces: np.ndarray) -> np.ndarray:
        return self.hydraulics.command_max * equilibrium_state(self.hydraulics, hold_forces)[0]

    def equivalent(self) -> NominalCylinder:
        return NominalCylinder.from_servo(self.hydraulics, basis="velocity", flow_switching=True)


__all__ = ["CylinderModel", "NominalCylinders", "ValveCylinders"]
