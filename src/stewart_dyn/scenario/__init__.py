"""TOML scenarios: the sections of a run (:mod:`~stewart_dyn.scenario.sections`), their schema
and ranges (:mod:`~stewart_dyn.scenario.schema`) and the loader of the packaged default and of
user files (:mod:`~stewart_dyn.scenario.loader`).

A scenario configures a whole run (plant, loop delay, controller design, identification,
tuning, robustness), so it sits above the layers it configures and below the ones that run it.

May import: core, hydraulics, model, sim, viz, control, identification.
"""

from typing import TYPE_CHECKING

from ..core.lazy import lazy_exports

if TYPE_CHECKING:  # imported on first use (core.lazy): start-up time of the CLI
    from .loader import load_scenario
    from .packaged import default_scenario_path
    from .sections import (DesignSection, IdentificationSection, ParetoSection, PlantSection, ReferenceSection,
                           RobustnessSection, Scenario, TuningSection)

__all__ = ["DesignSection", "IdentificationSection", "ParetoSection", "PlantSection", "ReferenceSection",
           "RobustnessSection", "Scenario", "TuningSection", "default_scenario_path", "load_scenario"]
if not TYPE_CHECKING:  # a type checker sees the imports above, and flags a name not among them
    __getattr__, __dir__ = lazy_exports(__name__, __file__)
