r"""The controller a rig runs: the designed SMCSPO of the scenario, its plant and reference.

:func:`deployed_design` gathers what :mod:`stewart_dyn.studies.evaluation` evaluates as
"SMCSPO" on the experiment plant: the Eq. 18 gains of ``[design]`` on the identified nominal
model (an ``identification.toml``; without one the Eq. 25 split of the plant's equivalent
cylinder), at the GA's :math:`\lambda_d` and design mode when a ``tuning.toml`` is given,
with the valve dead band compensated (:func:`~stewart_dyn.studies.evaluation.run_gains`).
The plant is the experiment rig as the evaluation protocol runs it
(:meth:`~stewart_dyn.sim.plant_config.PlantConfig.for_evaluation`, the scenario's ``[plant]`` delay
and valve), the reference the Fig. 6 motion of ``[reference]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..scenario.loader import load_scenario
from ..control import build_controller
from ..control.base import DiscreteController
from ..control.gains import Gains
from ..studies.evaluation import Run, run_gains
from ..core.exceptions import InputError
from ..identification import load_identification
from ..sim.plant_config import PlantConfig
from ..model.platform import Platform
from ..scenario.sections import Scenario
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import LegReference, paper_roll_translation
from ..tuning.fitness import default_nominal
from ..tuning.runner import TuningResult
from .arguments import DEFAULT_IDENTIFICATION, DEFAULT_TUNING



@dataclass(frozen=True)
class DeployedDesign:
    """The exported controller and what it was designed from.

    Attributes
    ----------
    controller : DiscreteController
        SMCSPO (Eqs. 8-15) with its parameter vector.
    gains : Gains
    plant : PlantConfig
        The experiment plant the rig simulates.
    reference : LegReference
        The Fig. 6 motion at the controller rate (one trajectory).
    scenario : Scenario
    platform : Platform
    lambda_d : float
        The design pole (rad/s).
    mode : str
        The Eq. 18 design mode.
    sources : dict
        ``{"scenario", "identification", "tuning"}``: the file each came from (or what stood in).
    """

    controller: DiscreteController
    gains: Gains
    plant: PlantConfig
    reference: LegReference
    scenario: Scenario
    platform: Platform
    lambda_d: float
    mode: str
    sources: dict[str, str]


def _optional(path: str | Path | None, default: Path) -> Path | None:
    """``path`` (which must exist), else ``default`` if it exists, else ``None``."""
    if path is None:
        return default if default.is_file() else None
    path = Path(path)
    if not path.is_file():
        raise InputError(f"file {str(path)!r} does not exist")
    return path


def deployed_design(scenario: str | Path | None = None, identification: str | Path | None = None,
                    tuning: str | Path | None = None, *, duration: float | None = None,
                    platform: Platform | None = None) -> DeployedDesign:
    """The designed SMCSPO for the experiment rig (module docstring).

    Parameters
    ----------
    scenario, identification, tuning : path, optional
        The scenario TOML (default the packaged one), an ``identification.toml`` and a
        ``tuning.toml``; ``None`` takes :data:`DEFAULT_IDENTIFICATION` and
        :data:`DEFAULT_TUNING` (relative to the working directory) where they exist.
    duration : float, optional
        Motion duration (s) of the Fig. 6 reference instead of ``[reference] duration``.
    """
    scen = load_scenario(scenario)
    plat = platform if platform is not None else Platform.from_urdf()
    plant = PlantConfig.for_evaluation("experiment", scen.plant.delay, valve=scen.plant.valve)
    idn, tun = _optional(identification, DEFAULT_IDENTIFICATION), _optional(tuning, DEFAULT_TUNING)
    nominal = (load_identification(idn, allow_flagged=True).nominal if idn is not None
               else default_nominal(plat, build_symbolic_model(plat), "experiment"))
    run = Run("smcspo", beta=scen.design.beta)
    lambda_d, mode = scen.design.lambda_d, scen.design.mode
    if tun is not None:
        result = TuningResult.from_toml(tun)
        run = Run("smcspo", beta=scen.design.beta, lambda_d=result.best["lambda_d"],
                  mode=result.settings.design_mode)
        lambda_d, mode = result.best["lambda_d"], result.settings.design_mode
    gains = run_gains(run, scen.design, nominal, plant.control_dt, plant=plant)
    controller = build_controller("smcspo", gains, predict=run.predicts(plant))
    kwargs = scen.reference.as_kwargs()
    if duration is not None:
        if not (isinstance(duration, (int, float)) and 0 < duration <= 3600):
            raise InputError(f"duration must be in (0, 3600] s, got {duration!r}")
        kwargs["duration"] = float(duration)
    reference = paper_roll_translation(plat, dt=plant.control_dt, **kwargs)
    sources = {"scenario": scen_source(scenario),
               "identification": str(idn) if idn is not None else "none: the Eq. 25 split of the rig's cylinders",
               "tuning": str(tun) if tun is not None else "none: the scenario's [design] lambda_d"}
    return DeployedDesign(controller, gains, plant, reference, scen, plat, float(lambda_d), str(mode), sources)


def scen_source(scenario: str | Path | None) -> str:
    """The scenario's name for the export's README."""
    return str(scenario) if scenario is not None else "the packaged data/paper.toml"
