r"""The robustness stage: draw plants, tune robustly, run the Monte-Carlo study, write outputs.

:func:`robustness_stage` is what ``stewart-dyn robustness`` runs and what ``reproduce``
can call: the scenario's ``[robustness]`` table (:class:`RobustnessSettings`) sets the
number of plants, seeds, the failure threshold and the robust GA; the tolerances come
from ``data/robustness.toml`` (or the file ``spread``). Compared: SMC (raw and filtered
velocity), SMCSPO at the Eq. 18 design, SMCSPO at the GA's :math:`\lambda_d` of
``results/tuning.toml`` (``reproduce``'s paper GA) and, with ``tuning``, at the robust GA's
(:mod:`stewart_dyn.tuning.robust`, fitted on ``tuning_plants`` plants of another seed than
the study's) and at that of the same GA (settings, seed, budget) on the nominal plant.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from ...core import validate
from ...core.options import DesignMode
from ...core.outlock import output_lock
from ...core.progress import messages
from ...model.nominal import NominalModel
from ...model.trajectory import paper_roll_translation
from ...scenario.schema import LAMBDA_MAX, check_section
from ...scenario.sections import RobustnessSection, Scenario
from ...sim.plant_config import PlantConfig
from ...tuning import TuningResult
from ...tuning.fitness import RolloutFitness
from ...tuning.robust import robust_tuning
from ...tuning.runner import run_tuning, settings_from_scenario
from ...tuning.runner import write_outputs as write_tuning
from ..evaluation import Run
from .plots import study_section, write_outputs
from .spread import PlantSpread
from .study import SCENARIOS, StudyInputs, StudyResult, run_study, study_runs

logger = logging.getLogger(__name__)

#: Where ``reproduce`` writes the paper GA's result; its lambda_d is the default GA value.
DEFAULT_TUNING = Path("results") / "tuning.toml"


#: The ``[robustness]`` table of a scenario (``data/paper.toml`` documents each field).
RobustnessSettings = RobustnessSection


@dataclass
class RobustnessResult:
    """The study, the robust GA's and the same GA's nominal-plant result (``TuningResult``
    or ``None``), the tuning.toml GA's lambda_d (rad/s) and the output paths."""

    study: StudyResult
    robust_ga: Any
    nominal_ga: Any
    lambda_ga: float
    paths: dict[str, Path]


def default_ga(scenario: Scenario, tuning_toml: Path = DEFAULT_TUNING) -> tuple[float, DesignMode, str]:
    """``(lambda_d, design mode, where from)`` of the nominal-plant GA: ``tuning_toml`` if it
    exists, else the scenario's ``[design] lambda_d`` with the ``[tuning]`` design mode."""
    if Path(tuning_toml).exists():
        result = TuningResult.from_toml(tuning_toml)
        return result.best["lambda_d"], result.settings.design_mode, str(tuning_toml)
    return float(scenario.design.lambda_d), scenario.tuning.design_mode, "the scenario's [design]"


def _ga_pair(plat: Any, nominal: NominalModel, scenario: Scenario, spread: PlantSpread, settings: RobustnessSettings,
             reference: Any, out: Path, resume: bool, log: Callable[[str], None] | None) -> tuple[Any, Any]:
    """The robust GA (``out/robust_tuning``) and, with the same GA settings and seed, the
    nominal-plant GA (``out/nominal_tuning``): the same search, one fitness or the other."""
    tuning = settings_from_scenario(scenario, population=settings.tuning_population,
                                    generations=settings.tuning_generations, plant="experiment",
                                    duration=float(reference.t[-1]), hold=reference.hold_duration)
    config = PlantConfig.for_evaluation("experiment", scenario.plant.delay, valve=scenario.plant.valve)
    plants = spread.draw(settings.tuning_plants, settings.tuning_seed, hydraulics=config.hydraulics, platform=plat)
    robust = robust_tuning(tuning, plants, spread, quantile=settings.quantile, platform=plat, nominal=nominal,
                           reference=reference, out_dir=out / "robust_tuning", resume=resume, progress=log)
    write_tuning(robust, out / "robust_tuning")
    fitness = RolloutFitness(tuning, platform=plat, nominal=nominal, reference=reference)
    nominal_ga = run_tuning(tuning, out_dir=out / "nominal_tuning", resume=resume, fitness=fitness, progress=log)
    write_tuning(nominal_ga, out / "nominal_tuning")
    return robust, nominal_ga


def robustness_stage(plat: Any, nominal: NominalModel, scenario: Scenario, out: str | Path,
                     log: Callable[[str], None] | None = None, *, settings: RobustnessSettings | None = None,
                     lambda_ga: float | None = None, ga_mode: DesignMode | None = None, resume: bool = False,
                     scheduler: str | None = None) -> RobustnessResult:
    """The whole robustness study into ``out`` (figures/, tables/, robust_tuning/, the
    checkpoint); ``nominal`` is the controllers' nominal model of the experiment plant,
    ``lambda_ga`` (rad/s) and ``ga_mode`` the nominal-plant GA's result (default:
    :func:`default_ga`). ``out`` is locked for the run (:func:`~stewart_dyn.core.outlock.output_lock`;
    another process holding it: :class:`~stewart_dyn.core.exceptions.OutputInUseError`)."""
    settings = check_section("robustness", settings or scenario.robustness, "robustness settings")
    if lambda_ga is not None:
        validate.positive(lambda_ga, "robustness_stage: lambda_ga", "rad/s", high=LAMBDA_MAX)
    with output_lock(out, "the robustness stage (robustness_stage)"):
        return _stage(plat, nominal, scenario, Path(out), messages(log, logger), settings, lambda_ga, ga_mode,
                      resume, scheduler)


def _stage(plat: Any, nominal: NominalModel, scenario: Scenario, out: Path, say: Callable[[str], None],
           settings: RobustnessSettings, lambda_ga: float | None, ga_mode: DesignMode | None, resume: bool,
           scheduler: str | None) -> RobustnessResult:
    """:func:`robustness_stage` with ``out`` locked."""
    spread = PlantSpread.from_toml(settings.spread or None)
    config = replace(PlantConfig.for_evaluation("experiment", scenario.plant.delay,
                                                valve=scenario.plant.valve), spread=spread)
    reference = paper_roll_translation(plat, **scenario.reference.as_kwargs())
    lam, mode, where = default_ga(scenario)
    lam, mode = (lam if lambda_ga is None else float(lambda_ga)), (ga_mode or mode)
    say(f"robustness: {settings.plants} plants (seed {settings.seed}), nominal GA lambda_d = {lam:.2f} rad/s "
        f"({mode} design, from {where if lambda_ga is None else 'the argument'})")
    source = "lambda_d" if lambda_ga is None and where == "the scenario's [design]" else "reproduce GA"
    runs = study_runs(scenario.design, lam, mode, source)
    robust = nominal_ga = None
    if settings.tuning:
        say(f"robust GA: {settings.quantile:g} quantile of S_e over {settings.tuning_plants} plants "
            f"(seed {settings.tuning_seed}), {settings.tuning_generations} generations of {settings.tuning_population}; "
            "then the same GA on the nominal plant")
        robust, nominal_ga = _ga_pair(plat, nominal, scenario, spread, settings, reference, out, resume, say)
        for name, res in (("robust GA", robust), ("nominal-plant GA", nominal_ga)):
            runs[f"SMCSPO {name} {res.best['lambda_d']:.1f}"] = Run(
                "smcspo", beta=scenario.design.beta, lambda_d=res.best["lambda_d"], mode=res.settings.design_mode)
    plants = spread.draw(settings.plants, settings.seed, hydraulics=config.hydraulics, platform=plat)
    inputs = StudyInputs(config, spread, plants, nominal, scenario.design, reference, runs,
                         seed=int(scenario.tuning.seed), urdf=scenario.plant.urdf_path, precision=settings.precision)
    study = run_study(inputs, scenarios=SCENARIOS, batch=settings.batch, failure_rms_mm=settings.failure_rms_mm,
                      failure_peak_mm=settings.failure_peak_mm,
                      out=out, resume=resume, scheduler=scheduler, platform=plat, log=say)
    if robust is not None and nominal_ga is not None:      # the GA pair, run together
        study.extra["robust"] = robust_note(study, nominal_ga.best["lambda_d"], robust.best["lambda_d"],
                                            settings)
    paths = write_outputs(study, out)
    return RobustnessResult(study, robust, nominal_ga, lam, paths)


def report_section(result: RobustnessResult) -> str:
    """The report's robustness section (HTML, figures embedded) of :func:`robustness_stage`'s result."""
    return study_section(result.study, result.paths)


def robust_note(study: StudyResult, lam_nominal: float, lam_robust: float, settings: RobustnessSettings) -> str:
    """One sentence: the nominal-plant and the robust GA designs on the Monte-Carlo set."""
    parts = []
    for s in study.scenarios:
        rows = {r["controller"]: r for r in study.summary() if r["scenario"] == s}
        a, b = rows[f"SMCSPO nominal-plant GA {lam_nominal:.1f}"], rows[f"SMCSPO robust GA {lam_robust:.1f}"]
        parts.append(f"{s}: RMS median / q90 {a['rms_mm_median']:.3f} / {a['rms_mm_q90']:.3f} mm (nominal GA) "
                     f"against {b['rms_mm_median']:.3f} / {b['rms_mm_q90']:.3f} mm (robust GA), failures "
                     f"{100 * a['failure_rate']:.1f} % against {100 * b['failure_rate']:.1f} %")
    return (f"Robust GA ({settings.quantile:g} quantile of S_e over {settings.tuning_plants} drawn plants of "
            f"another seed, {settings.tuning_generations} generations of {settings.tuning_population}): lambda_d = "
            f"{lam_robust:.2f} rad/s; the same GA on the nominal plant: {lam_nominal:.2f} rad/s. On the Monte-Carlo "
            "set " + "; ".join(parts) + ".")


__all__ = ["DEFAULT_TUNING", "RobustnessResult", "RobustnessSettings", "default_ga", "report_section",
           "robust_note", "robustness_stage"]
