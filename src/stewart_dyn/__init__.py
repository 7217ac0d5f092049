"""stewart-dyn: modelling, identification and SMCSPO control of hydraulic Stewart platforms.

>>> from stewart_dyn import Platform
>>> plat = Platform.from_urdf()
>>> plat.inverse_kinematics(plat.home_pose).round(4).tolist()
[1.2003, 1.2003, 1.2003, 1.2003, 1.2003, 1.2003]

The exceptions load with the package; ``Platform``, ``NominalModel`` and ``LoopDelay`` (and so
Pinocchio, CasADi) on first use (:mod:`stewart_dyn.core.lazy`), so that importing any part of
the package, or ``stewart-dyn --help``, does not pay for them.
"""

from typing import TYPE_CHECKING

from .core.exceptions import (ConfigurationError, ForwardKinematicsError, IdentificationError, InputError, ModelError,
                         SimulationError, SingularityError, StewartDynError, WorkspaceError)
from .core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .sim.loop_delay import LoopDelay
    from .model.nominal import NominalModel
    from .model.platform import Platform

__all__ = [
    "Platform", "NominalModel", "LoopDelay", "StewartDynError", "ModelError", "ConfigurationError",
    "IdentificationError", "InputError", "WorkspaceError", "SingularityError", "ForwardKinematicsError",
    "SimulationError",
]
__version__ = "0.1.0"
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
