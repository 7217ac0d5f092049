"""Visualization: the platform in meshcat, live (:func:`view`) or recorded to HTML.

>>> from stewart_dyn import Platform
>>> from stewart_dyn.viz import PlatformScene
>>> sorted({s.link for s in PlatformScene(Platform.from_urdf()).shapes})[:3]
['base_link', 'cockpit', 'leg1_cross']

May import: core, hydraulics, model, sim (meshcat is optional and imported where used).
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .arguments import DEFAULT_FPS, add_animate_arguments, add_view_arguments
    from .recording import OfflineWindow, record_animation
    from .scene import ROOT, PlatformScene, VisualShape, resample, set_camera
    from .viewer import (demo_poses, load_poses, main, main_animate,
                         rollout_poses, run_animate, run_view, stop_server, view, write_results_animation)

__all__ = [
    "DEFAULT_FPS", "OfflineWindow", "record_animation", "ROOT", "PlatformScene", "VisualShape", "resample",
    "set_camera", "add_animate_arguments", "add_view_arguments", "demo_poses", "load_poses", "main",
    "main_animate", "rollout_poses", "run_animate", "run_view", "stop_server", "view",
    "write_results_animation",
]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
