"""Deployment: the designed SMCSPO as a standalone real-time C program
(:mod:`~stewart_dyn.deploy.export`) and the experiment plant as a simulated rig on UDP
(:mod:`~stewart_dyn.deploy.rig`), talking the packet of :mod:`~stewart_dyn.deploy.protocol`."""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .design import DeployedDesign, deployed_design
    from .export import SafetyLimits, build_project, export_controller
    from .protocol import Counters, Packet, Receiver, pack
    from .rig import Rig, open_socket
    from .rig_plant import RigPlant

__all__ = ["DeployedDesign", "deployed_design", "SafetyLimits", "build_project", "export_controller", "Counters",
           "Packet", "Receiver", "pack", "Rig", "open_socket", "RigPlant"]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
