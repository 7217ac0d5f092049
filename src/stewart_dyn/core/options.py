"""The option strings of the package as ``Literal`` types, and their allowed values.

A function that takes one of these options is annotated with the type (a type checker then
rejects a misspelt option); the tuple of allowed values (``typing.get_args``) is what the
run-time checks and the error messages list.

>>> PLANT_KINDS, DIRECTIONS
(('simulation', 'experiment'), ('expansion', 'retraction'))
"""

from __future__ import annotations

from typing import Literal, get_args

#: The two simulated platforms (:class:`~stewart_dyn.sim.plant_config.PlantConfig`).
PlantKind = Literal["simulation", "experiment"]
#: Motion direction of a cylinder (Eq. 23's spool constant), column order of (6, 2) tables.
Direction = Literal["expansion", "retraction"]
#: Eq. 18 design (:func:`~stewart_dyn.control.gains_from_lambda`).
DesignMode = Literal["compensated", "paper"]
#: GA objective (:class:`~stewart_dyn.tuning.TuningSettings`).
Objective = Literal["sliding", "tracking", "measured", "measured_effort"]
#: Loop structure of the identification model (:mod:`stewart_dyn.identification.model`).
LoopStructure = Literal["continuous", "sampled"]
#: Closed-loop controllers of :func:`~stewart_dyn.control.build_controller`.
ControllerName = Literal["smc", "smcspo"]
#: Observer-only controllers of :func:`~stewart_dyn.control.build_controller` (model-inverse
#: feed-forward, no feedback: :mod:`stewart_dyn.control.observers`).
ObserverName = Literal["so", "spo"]
#: Every name :func:`~stewart_dyn.control.build_controller` builds.
LoopName = Literal[ObserverName, ControllerName]

PLANT_KINDS: tuple[PlantKind, ...] = get_args(PlantKind)
DIRECTIONS: tuple[Direction, ...] = get_args(Direction)
DESIGN_MODES: tuple[DesignMode, ...] = get_args(DesignMode)
OBJECTIVES: tuple[Objective, ...] = get_args(Objective)
LOOPS: tuple[LoopStructure, ...] = get_args(LoopStructure)
CONTROLLERS: tuple[ControllerName, ...] = get_args(ControllerName)

__all__ = ["PlantKind", "Direction", "DesignMode", "Objective", "LoopStructure", "ControllerName",
           "ObserverName", "LoopName",
           "PLANT_KINDS", "DIRECTIONS", "DESIGN_MODES", "OBJECTIVES", "LOOPS", "CONTROLLERS"]
