"""Observers (SO, SPO), controllers (SMC, SMCSPO), Eq. 18 design and frequency analysis.

Every observer/controller is a :class:`DiscreteController` (CasADi step functions, see
:mod:`stewart_dyn.control.base`); gains come from :func:`gains_from_lambda` (Eq. 18).

May import: core, hydraulics, model, sim (the loop delay of a sampled cylinder loop).
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .base import (N_PARAMS, N_REFERENCE, PARAM_NAMES, PARAM_SCALARS, REFERENCE_SIGNALS, DiscreteController,
                       ParamView)
    from .controllers import CONTROLLERS, build_controller, sliding_mode_controller, smcspo
    from .design import gains_from_lambda, table2_ratios
    from .gains import MAX_LAMBDA_DT, Gains, RobustnessWarning
    from .observers import sliding_observer, sliding_perturbation_observer

__all__ = [
    "CONTROLLERS", "DiscreteController", "Gains", "MAX_LAMBDA_DT", "N_PARAMS", "N_REFERENCE", "PARAM_NAMES",
    "PARAM_SCALARS", "REFERENCE_SIGNALS", "ParamView", "RobustnessWarning", "build_controller", "gains_from_lambda",
    "sliding_mode_controller", "sliding_observer", "sliding_perturbation_observer", "smcspo",
    "table2_ratios",
]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
