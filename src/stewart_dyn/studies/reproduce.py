"""``stewart-dyn reproduce``: identify -> (tune) -> evaluate -> report, into one folder.

Writes under ``out`` (default ``results/``): ``identification.toml`` and the Table 1 files
(``identification/``), ``tuning.toml`` (when the scenario enables the GA), the figures
(``figures/``, PNG and SVG), ``tables/*.csv`` and a self-contained ``report.html``.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from .. import tuning as ga
from ..control import gains_from_lambda
from ..control.analysis import PlantKind as LoopPlant
from ..control.analysis import plot_pole_sweep, region_of_attraction
from ..control.stability import limit_table, plot_limits
from ..core.atomic import atomic_write_bytes
from ..core.atomic import writable_folder
from ..core.options import PLANT_KINDS, PlantKind
from ..core.outlock import output_lock
from ..core.progress import messages
from ..identification import ExperimentDesign, FitOptions, identify_platform, load_identification, write_outputs
from ..identification.on_plant import plant_respond_factory, spool_constants
from ..model.nominal import NominalModel
from ..model.platform import Platform
from ..model.split import linear_split
from ..model.symbolic import build_symbolic_model
from ..model.trajectory import paper_roll_translation
from ..scenario.loader import load_scenario
from ..scenario.sections import DesignSection, Scenario
from ..sim.plant_config import PlantConfig
from ..tuning import PAPER_LAMBDAS, TuningSettings
from ..tuning.fitness import RolloutFitness
from ..tuning.landscape import (
    GridRollouts,
    delay_landscapes,
    fitness_landscape,
    noise_landscapes,
    plot_landscapes,
    plot_seed_band,
    scipy_optimum,
    seed_landscapes,
)
from ..tuning.pareto import evaluate_design, pareto_front, plot_pareto
from . import design_warnings
from .evaluation import DIAGNOSTIC_RUNS, PLANT_RUNS, RUNS, SERVO_RIG, SERVO_RIG_RUNS, Run, evaluate_offset_start, evaluate_plant
from .reproduce_report import (Landscapes, PipelineResults, design_section, pareto_section, robustness_sections,
                               write_pipeline_report)
from .robustness.stage import robustness_stage
from .stage_times import StageTimes

logger = logging.getLogger(__name__)

def plant_configs(scenario: Scenario) -> dict[PlantKind, PlantConfig]:
    """Both plants as the scenario's protocol runs them (``[plant]`` loop delay and
    experiment valve, unloaded start; :meth:`~stewart_dyn.sim.plant_config.PlantConfig.for_evaluation`)."""
    plant = scenario.plant
    return {kind: PlantConfig.for_evaluation(kind, plant.delay, valve=plant.valve)
            for kind in PLANT_KINDS}


#: Where each plant's identification goes: ``out/identification/<kind>/`` and this copy.
IDENTIFICATION_FILES = {"simulation": "identification.toml", "experiment": "identification_experiment.toml"}


#: The cylinders whose identification figures the report shows (``identify_stage``'s default).
REPORT_FIGURE_LEGS = (1,)


def identify_stage(plat, sym, scenario: Scenario, kind: PlantKind, out: Path, log=None,
                   all_figures: bool = False):
    """Signal-compression identification of plant ``kind`` (Table 1), as the paper did: the
    digital P loop on each cylinder and direction, fitted by the sampled-loop 2nd-order
    model. Returns the loaded table (flagged fits allowed, fits that identified nothing
    refused) and the analytic Eq. 25 split of the plant's equivalent cylinder. Writes the
    fit figures of :data:`REPORT_FIGURE_LEGS` (both directions; the report's), with
    ``all_figures`` those of every cylinder and the test signal."""
    idn = scenario.identification
    kp, hold_gain, delay = idn.loop(kind)
    config = PlantConfig.for_evaluation(kind, scenario.plant.identification_delay(delay),
                                        valve=scenario.plant.valve)
    design = ExperimentDesign(amplitude=1e-3 * idn.amplitude_mm)
    ramp = 1e-3 * idn.ramp_mm_s
    factory = plant_respond_factory(plat, config, kp, ramp_speed=ramp, hold_gain=hold_gain,
                                    hold_damping=idn.loop_damping(kind), start_offset=0.5 * ramp * design.duration_s)
    split = linear_split(plat, sym, config.equivalent_cylinder)
    options = FitOptions(loop="sampled", delay=config.delay.loop_samples)
    rig = f", {scenario.plant.valve} valve" if kind == "experiment" else ""
    pid = identify_platform(factory, kp, spool_constants(config), design=design, ramp_speed=ramp,
                            options=options, system=f"{kind} plant{rig}",
                            notes="stewart-dyn reproduce", progress=log)
    files = write_outputs(pid, out / "identification" / kind, reference=split.reference(kp), plots=True,
                          plot_legs=None if all_figures else REPORT_FIGURE_LEGS, progress=log)
    atomic_write_bytes(out / IDENTIFICATION_FILES[kind], Path(files["toml"]).read_bytes())
    return load_identification(out / IDENTIFICATION_FILES[kind], allow_flagged=True), split


def tune_stage(plat, nominal, scenario: Scenario, reference, out: Path, log=None) -> dict:
    """GA over lambda_d (Eqs. 19-20) when the scenario enables it: ``{"paper GA": result}``
    (the ``[tuning]`` design and objective, outputs in ``out``) and, with ``project_ga``,
    ``"project GA"`` (the ``[design]`` mode, true-error objective, in ``out/tuning_project``)."""
    tuning = scenario.tuning
    if not tuning.enabled:
        return {}
    out_runs = {"paper GA": ga.reproduce_stage(plat, nominal, scenario, reference, out, log=log)}
    if tuning.project_ga:
        out_runs["project GA"] = ga.reproduce_stage(plat, nominal, scenario, reference, out / "tuning_project",
                                                    log=log, design_mode=scenario.design.mode,
                                                    objective="tracking")
    return out_runs


def evaluate_stage(plat, configs: dict, nominals: dict, design: DesignSection, ref, tuned, log=None,
                   analytic: dict | None = None, servo_rig: PlantConfig | None = None) -> dict:
    """SMC vs SMCSPO (:data:`RUNS`, :data:`DIAGNOSTIC_RUNS`, SMCSPO at the GA's lambda_d,
    each plant's own :data:`PLANT_RUNS`, and with ``analytic`` nominal models
    ``{kind: NominalModel}`` the SMCSPO designed on the analytic Eq. 25 split instead of
    the identified model) on both plants: ``{kind: PlantEvaluation}``; with ``servo_rig``
    also :data:`SERVO_RIG_RUNS` on that rig, under :data:`SERVO_RIG`."""
    runs = {**RUNS, **DIAGNOSTIC_RUNS}
    for label, result in tuned.items():
        runs[f"SMCSPO {label}"] = Run("smcspo", beta=design.beta, lambda_d=result.best["lambda_d"],
                                      mode=result.settings.design_mode)
    extra = {kind: dict(plant_runs) for kind, plant_runs in PLANT_RUNS.items()}
    for kind, nominal in (analytic or {}).items():
        extra[kind]["SMCSPO analytic nominal"] = Run("smcspo", beta=design.beta, nominal=nominal)
    out = {kind: evaluate_plant(plat, cfg, nominals[kind], design, ref, runs={**runs, **extra[kind]},
                                progress=log)
           for kind, cfg in configs.items()}
    if servo_rig is not None and analytic:
        # the same lands and flow rating as the proportional rig: the same equivalent cylinder and split
        out[SERVO_RIG] = evaluate_plant(plat, servo_rig, analytic["experiment"], design, ref,
                                        runs=SERVO_RIG_RUNS, progress=log, label=SERVO_RIG)
    return out



def servo_rig_config(scenario: Scenario) -> PlantConfig | None:
    """The servo-valve rig as the protocol runs it, unless it is the scenario's rig already."""
    plant = scenario.plant
    if plant.valve == "servo":
        return None
    return PlantConfig.for_evaluation("experiment", plant.delay, valve="servo")


def _settings(scenario: Scenario, ref, kind: PlantKind, **changes):
    """The paper GA's settings of the scenario for the plant ``kind`` (lambda_d free)."""
    t, d = scenario.tuning, scenario.design
    return TuningSettings(lambda_d=(t.lambda_min, t.lambda_max), beta=d.beta, eps_o=d.eps_o,
                          eps_s=d.eps_s, seed=t.seed, plant=kind, duration=float(ref.t[-1]),
                          hold=ref.hold_duration, design_mode=t.design_mode, objective=t.objective,
                          delay_samples=scenario.plant.delay_samples,
                          delay_placement=scenario.plant.delay_placement,
                          computation_delay=scenario.plant.computation_delay).with_changes(**changes)


#: Sensor noise levels (m) of the noise landscapes: a fine encoder, the rig's, a coarse one.
NOISE_LEVELS = (5e-6, 2e-5, 5e-5)
#: The objectives compared on the tuning plant (:mod:`stewart_dyn.tuning.objectives`).
LANDSCAPE_OBJECTIVES = ("sliding", "tracking", "measured", "measured_effort")


def landscape_stage(plat, nominals: dict, scenario: Scenario, ref, out: Path, tuned: dict, log=None) -> Landscapes:
    """The GA fitness over a dense lambda_d grid: no delay, the command's and a stale
    sensor's on both plants; five noise seeds, both designs and every objective of
    :data:`LANDSCAPE_OBJECTIVES`, the noise levels :data:`NOISE_LEVELS` for Eq. 19 and the
    measured error with input activity, and scipy's bounded minimizer on the tuning plant."""
    say = messages(log, logger)
    t = scenario.tuning
    lambdas = np.linspace(t.lambda_min, t.lambda_max, 22)
    kind = t.plant
    rollouts = GridRollouts(LANDSCAPE_OBJECTIVES)    # landscapes that differ only in scoring share one
    common = dict(platform=plat, reference=ref, rollouts=rollouts)

    def told(landscapes: list) -> list:
        for ls in landscapes:
            say(f"  {ls.label}: best lambda_d {ls.best_lambda:.1f} rad/s, f = {ls.evaluation.fitness.max():.4g}")
        return landscapes

    delay = [ls for k, nominal in nominals.items()
             for ls in told(delay_landscapes(_settings(scenario, ref, k), lambdas, nominal=nominal, **common))]
    seeds = seed_landscapes(_settings(scenario, ref, kind), lambdas, range(1, 6), nominal=nominals[kind], **common)
    objectives = [told([fitness_landscape(_settings(scenario, ref, kind, design_mode=mode, objective=obj), lambdas,
                                          nominal=nominals[kind], label=f"{mode} design, {obj} objective",
                                          **common)])[0]
                  for mode in ("paper", "compensated") for obj in LANDSCAPE_OBJECTIVES]
    noise = {obj: told(noise_landscapes(_settings(scenario, ref, kind, objective=obj), lambdas, NOISE_LEVELS,
                                        nominal=nominals[kind], **common))
             for obj in ("sliding", "measured_effort")}
    say(f"  {rollouts.run} grid rollouts for {rollouts.run + rollouts.reused} landscapes (the others share one)")
    scipy = scipy_optimum(_settings(scenario, ref, kind), (t.lambda_min, t.lambda_max),
                          nominal=nominals[kind], platform=plat, reference=ref)
    marks = dict(PAPER_LAMBDAS) | {label: r.best["lambda_d"] for label, r in tuned.items()}
    result = Landscapes(delay, seeds, objectives, scipy, {}, noise)
    band_marks = ({"GA best": tuned["paper GA"].best["lambda_d"]} if "paper GA" in tuned else {}) | {
        "sweep best (seed mean)": result.sweep_best(), "scipy bounded": scipy[0]}
    figures = out / "figures"
    result.figures = {
        "delay": plot_landscapes(delay, figures, marks=marks, title="Paper GA fitness over lambda_d by loop delay"),
        "seeds": plot_seed_band(seeds, figures, marks=band_marks,
                                title=f"Paper GA fitness over lambda_d on the {kind} plant, 5 sensor-noise seeds"),
        "objectives": plot_landscapes(objectives, figures, name="ga_landscape_objectives", marks=marks,
                                      normalize=True, title=f"Objectives over lambda_d on the {kind} plant "
                                                            "(each normalized by its maximum)"),
        "noise": plot_landscapes([ls for group in noise.values() for ls in group], figures,
                                 name="ga_landscape_noise", normalize=True,
                                 title=f"Eq. 19 and the measured error with input activity over the sensor noise "
                                       f"({kind} plant)")}
    say(f"  seed-mean sweep best {result.sweep_best():.1f} rad/s; scipy bounded {scipy[0]:.2f} rad/s "
            f"(f = {scipy[1]:.4g}, {scipy[2]} evaluations)")
    return result


#: Loop delays (periods) of the stability-limit figure: none, a computation delay, the default
#: one period, one and a half, two.
DELAYS_OF_THE_LIMIT_FIGURE = (0.0, 0.5, 1.0, 1.5, 2.0)


def design_stage(nominals: dict, scenario: Scenario, out: Path, log=None) -> tuple[list[Path], list[dict], dict]:
    """Eq. 18 designs compared: the closed-loop poles against lambda_d (experiment nominal),
    the stable lambda_d limit of SMC and both SMCSPO designs against the loop delay
    (:func:`~stewart_dyn.control.stability.limit_table`) and the region of attraction of the
    saturated SPO, paper vs compensated. Returns the figures, the regions and the limits."""
    d = scenario.design
    png = plot_pole_sweep(nominals["experiment"], np.linspace(8.0, 50.0, 22), out / "figures")
    limits = limit_table(nominals["experiment"], delays=DELAYS_OF_THE_LIMIT_FIGURE)
    limit_png = plot_limits(limits, out / "figures")
    rows = []
    cases: dict[str, tuple[NominalModel, LoopPlant]] = {
        "inertial nominal, double integrator": (NominalModel.uniform(100.0, 1e-9, 3000.0, 3000.0), "integrator"),
        "damped nominal (d = 22 1/s), nominal leg": (NominalModel.uniform(90.0, 2000.0, 91.0, 91.0), "leg")}
    for case, (nominal, plant) in cases.items():
        for mode in ("paper", "compensated"):
            g = gains_from_lambda(d.lambda_d, eps_o=d.eps_o, eps_s=3.0, beta=1.0, nominal=nominal, mode=mode, u_max=1e30)
            rows.append({"case": case, "design": mode,
                         "position error (x eps_o)": region_of_attraction(g, "position", plant=plant),
                         "perturbation step (x linear limit)": region_of_attraction(g, "perturbation", plant=plant)})
    for r in rows:
        messages(log, logger)(f"  region of attraction, {r['case']}, {r['design']}: position {r['position error (x eps_o)']:.3g} "
                f"eps_o, step {r['perturbation step (x linear limit)']:.3g} x linear limit")
    return [png, limit_png], rows, limits


def pareto_stage(plat, nominal, scenario: Scenario, ref, out: Path, log=None):
    """NSGA-II over the four design variables, two objectives (:mod:`stewart_dyn.tuning.pareto`),
    on the tuning plant; ``(result, figure, marks)`` or ``None`` when disabled."""
    pa, t, d = scenario.pareto, scenario.tuning, scenario.design
    if not pa.enabled:
        return None
    settings = _settings(scenario, ref, t.plant, design_mode=d.mode,
                         lambda_d=(t.lambda_min, pa.lambda_max), beta=(0.0, pa.beta_max),
                         eps_o=(pa.eps_o_min, pa.eps_o_max), eps_s=(pa.eps_s_min, pa.eps_s_max))
    fitness = RolloutFitness(settings, platform=plat, nominal=nominal, reference=ref)
    result = pareto_front(settings, population=pa.population, generations=pa.generations,
                          seed=t.seed, progress=log, fitness=fitness)
    designs = {"paper design (Table 2 gains, eps_s 0.5)": None,
               f"our design (lambda_d {d.lambda_d:g}, eps_s {d.eps_s:g})": d.eps_s}
    marks = {}
    for label, eps_s in designs.items():
        values = {"lambda_d": d.lambda_d, "beta": d.beta, "eps_o": d.eps_o, "eps_s": eps_s or 0.5}
        scoring = fitness if eps_s else RolloutFitness(settings.with_changes(design_mode="paper"),
                                                       platform=plat, nominal=nominal, reference=ref,
                                                       loop=fitness.loop)
        marks[label] = evaluate_design(scoring, values)
    return result, plot_pareto(result, out / "figures", marks=marks), marks


def robustness_stage_of(plat, nominal, scenario: Scenario, out: Path, tuned: dict, log=None):
    """The Monte-Carlo study (:mod:`stewart_dyn.studies.robustness`) on the experiment plant with its
    identified nominal model, SMCSPO also at the paper GA's lambda_d (the scenario's
    ``[design]`` one when the GA is off); ``None`` when ``[robustness] enabled`` is false."""
    if not scenario.robustness.enabled:
        return None
    ga = tuned.get("paper GA")
    lam = ga.best["lambda_d"] if ga else scenario.design.lambda_d
    mode = ga.settings.design_mode if ga else scenario.design.mode
    return robustness_stage(plat, nominal, scenario, out / "robustness", log, lambda_ga=lam, ga_mode=mode)


def offset_stage(plat, configs: dict, nominals: dict, design: DesignSection, log=None) -> dict:
    """Both plants released 40 mm low in heave (:func:`evaluate_offset_start`)."""
    return {kind: evaluate_offset_start(plat, cfg, nominals[kind], design, progress=log)
            for kind, cfg in configs.items()}


def run(out: str | Path = "results", config: str | Path | None = None, skip_tuning: bool = False,
        log=None, all_figures: bool = False) -> Path:
    """The whole pipeline; returns the path of ``report.html`` (``all_figures``: also the
    identification figure of every cylinder, :func:`identify_stage`). ``out`` is locked for the run
    (:func:`~stewart_dyn.core.outlock.output_lock`; held by another process:
    :class:`~stewart_dyn.core.exceptions.OutputInUseError`); a re-run after an interruption
    resumes the GA from its checkpoint and rewrites every other file (each atomically)."""
    scenario = load_scenario(config)          # a bad scenario writes nothing
    out = writable_folder(out)                 # checked before any work
    if skip_tuning:
        scenario = scenario.with_changes("tuning", enabled=False)
    with output_lock(out, "stewart-dyn reproduce (studies.reproduce.run)"):
        return _pipeline(out, scenario, messages(log, logger), all_figures)


def _pipeline(out: Path, scenario: Scenario, say, all_figures: bool = False) -> Path:
    """:func:`run` with ``out`` locked; one ``time:`` line per stage (:class:`StageTimes`)."""
    t0 = time.perf_counter()
    clock = StageTimes(say)
    plat = Platform.from_urdf(scenario.plant.urdf_path)
    sym = build_symbolic_model(plat)
    ref = paper_roll_translation(plat, **scenario.reference.as_kwargs())
    with design_warnings.collected() as violations:   # said once, in the report
        configs = plant_configs(scenario)
        say("1/5 identification (signal compression, both plants)")
        with clock.stage("identification"):
            identified = {kind: identify_stage(plat, sym, scenario, kind, out, say, all_figures)
                          for kind in configs}
        nominals = {kind: table.nominal for kind, (table, _) in identified.items()}
        analytic = {kind: split.nominal for kind, (_, split) in identified.items()}
        say(f"2/5 tuning (GA over lambda_d, {scenario.tuning.plant} plant)" if scenario.tuning.enabled
            else "2/5 tuning: skipped")
        with clock.stage("tuning"):
            tuned = tune_stage(plat, nominals[scenario.tuning.plant], scenario, ref, out, say)
        design = scenario.design
        say(f"3/5 evaluation: SMC vs SMCSPO, lambda_d = {design.lambda_d:g}")
        with clock.stage("evaluation"):
            evs = evaluate_stage(plat, configs, nominals, design, ref, tuned, say, analytic=analytic,
                                 servo_rig=servo_rig_config(scenario))
        say("4/5 fitness landscapes over lambda_d (delay, noise seeds, objectives), a start away from home")
        with clock.stage("landscapes"):
            lands = landscape_stage(plat, nominals, scenario, ref, out, tuned, say)
        with clock.stage("offset start"):
            offsets = offset_stage(plat, configs, nominals, design, say)
        with clock.stage("design"):
            design_pngs, regions, limits = design_stage(nominals, scenario, out, say)
        with clock.stage("Pareto"):
            pareto = pareto_stage(plat, nominals[scenario.tuning.plant], scenario, ref, out, say)
        say("robustness: SMC vs SMCSPO over drawn plants (Monte Carlo)" if scenario.robustness.enabled
            else "robustness: skipped")
        with clock.stage("robustness"):
            robust = robustness_stage_of(plat, nominals["experiment"], scenario, out, tuned, say)
    if violations:
        say(f"{sum(violations.values())} designs outside the robustness condition K >= k1^2/eps_o "
            "(as designed; listed once in the report)")
    say("5/5 figures, tables, report")
    with clock.stage("figures and report"):
        results = PipelineResults(scenario=scenario, reference=ref,
                                  splits={k: sp for k, (_, sp) in identified.items()}, evaluations=evs,
                                  tuned=tuned, landscapes=lands, offsets=offsets, nominals=nominals,
                                  extra_sections=[design_section(design_pngs, regions, limits),
                                                  *pareto_section(pareto), *robustness_sections(robust),
                                                  *filter(None, [design_warnings.note_section(violations)])])
        report = write_pipeline_report(plat, results, out, seconds=time.perf_counter() - t0)
    say(clock.summary())
    say(f"wrote {report} in {time.perf_counter() - t0:.0f} s")
    return report


__all__ = ["run", "plant_configs", "IDENTIFICATION_FILES", "identify_stage",
           "tune_stage", "evaluate_stage", "landscape_stage", "robustness_stage_of", "offset_stage",
           "Landscapes"]
