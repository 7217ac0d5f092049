"""stewart-dyn: modelling, identification and SMCSPO control of hydraulic Stewart platforms.

>>> from stewart_dyn import Platform
>>> plat = Platform.from_urdf()
>>> plat.inverse_kinematics(plat.home_pose).round(4).tolist()
[1.2003, 1.2003, 1.2003, 1.2003, 1.2003, 1.2003]
"""

from .core.exceptions import (ConfigurationError, ForwardKinematicsError, IdentificationError, InputError, ModelError,
                         SimulationError, SingularityError, StewartDynError, WorkspaceError)
from .sim.loop_delay import LoopDelay
from .model.nominal import NominalModel
from .model.platform import Platform

__all__ = [
    "Platform", "NominalModel", "LoopDelay", "StewartDynError", "ModelError", "ConfigurationError",
    "IdentificationError", "InputError", "WorkspaceError", "SingularityError", "ForwardKinematicsError",
    "SimulationError",
]
__version__ = "0.1.0"
