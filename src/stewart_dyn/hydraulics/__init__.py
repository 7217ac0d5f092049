r"""Cylinder models: the nominal linear cylinder (paper Eq. 23 / 26) and a servo-hydraulic one.

* :mod:`~stewart_dyn.hydraulics.linear`: :class:`NominalCylinder` and :func:`nominal_force`,
  :math:`M_A \ddot l + C_A \dot l + U_P = K_{SV} U_A`, Eq. 26 per leg (one :math:`K_{SV}`)
  or its flow-switched variant (:math:`C_A` per direction); used by the "simulation" plant
  and by controller design.
* :mod:`~stewart_dyn.hydraulics.parameters`: :class:`ServoHydraulicCylinder`, the physical
  parameters with SI defaults and TOML input/output.
* :mod:`~stewart_dyn.hydraulics.servo`: :func:`hydraulic_derivatives` (spool with slew
  limit, lapped lands, orifices, chamber pressures, friction, end stops); used by the
  "experiment" plant.
* :mod:`~stewart_dyn.hydraulics.operating`: :func:`equilibrium_state`,
  :func:`steady_motion`, :func:`stiffness_hint` and :func:`rk4_max_step`.

Every model function accepts numpy values or CasADi ``SX``/``MX``/``DM`` expressions.

May import: :mod:`stewart_dyn.core` only (the model and the plants build on it).
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .linear import NominalCylinder, next_direction, nominal_force
    from .operating import (PLANT_PERIOD, SteadyMotion, StiffnessHint, equilibrium_state,
                            rk4_max_step, steady_motion, stiffness_hint)
    from .parameters import DEFAULT_TABLE, ServoHydraulicCylinder
    from .servo import (N_HYDRAULIC_STATES, end_stop_force, friction_force, hydraulic_derivatives,
                        mass_load_derivatives, valve_flows)

__all__ = [
    "DEFAULT_TABLE", "N_HYDRAULIC_STATES", "PLANT_PERIOD", "NominalCylinder",
    "ServoHydraulicCylinder", "SteadyMotion", "StiffnessHint", "end_stop_force",
    "equilibrium_state", "friction_force", "hydraulic_derivatives", "mass_load_derivatives",
    "next_direction", "nominal_force", "rk4_max_step", "steady_motion", "stiffness_hint", "valve_flows",
]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
