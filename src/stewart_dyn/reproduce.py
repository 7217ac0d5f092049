"""``stewart-dyn reproduce``: identify -> (tune) -> evaluate -> report, into one folder.

Writes under ``out`` (default ``results/``): ``identification.toml`` and the Table 1 files
(``identification/``), ``tuning.toml`` (when the scenario enables the GA), the figures
(``figures/``, PNG and SVG), ``tables/*.csv`` and a self-contained ``report.html``.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np

from .config import load_scenario
from .control.design import table2_ratios
from .control.plots import plot_fig3, plot_fig4
from .evaluation import DIAGNOSTIC_RUNS, RUNS, SYMMETRIC_RUNS, Run, evaluate_plant
from .figures import (fig6_reference, fig7_simulation, fig8_compensation, fig_experiment,
                      metrics_table, save, write_csv)
from .hydraulics import NominalCylinder
from .identification import (ExperimentDesign, FitOptions, identify_platform, load_identification,
                             write_outputs)
from .identification.on_plant import plant_respond_factory, spool_constants
from .plant import PlantConfig
from .platform import Platform
from .report import section, write_report
from .split import linear_split
from .symbolic import build_symbolic_model
from .trajectory import paper_roll_translation

#: Label of the SMCSPO run at the GA's lambda_d in the tracking table.
GA_LABEL = "SMCSPO GA lambda_d"


def plant_configs(scenario: dict) -> dict[str, PlantConfig]:
    """Both plants as the scenario's protocol runs them (``[plant]`` sample delay, unloaded
    start; :meth:`~stewart_dyn.plant.PlantConfig.for_evaluation`)."""
    delay = scenario["plant"]["delay_samples"]
    return {kind: PlantConfig.for_evaluation(kind, delay) for kind in ("simulation", "experiment")}


def identify_stage(plat, sym, scenario: dict, config: PlantConfig, out: Path, log=print):
    """Signal-compression identification of the simulation plant ``config`` (Table 1)."""
    idn = scenario["identification"]
    design = ExperimentDesign(amplitude=1e-3 * idn["amplitude_mm"])
    ramp = 1e-3 * idn["ramp_mm_s"]
    factory = plant_respond_factory(plat, config, idn["kp"], ramp_speed=ramp, hold_gain=idn["hold_gain"],
                                    hold_damping=idn["hold_damping"], start_offset=0.5 * ramp * design.duration_s)
    split = linear_split(plat, sym, config.cylinder)
    reference = split.reference(idn["kp"])
    options = FitOptions(loop="sampled", delay=config.sensor.delay_samples)
    pid = identify_platform(factory, idn["kp"], spool_constants(config), design=design, ramp_speed=ramp,
                            options=options, system="simulation plant",
                            notes="stewart-dyn reproduce", progress=log)
    files = write_outputs(pid, out / "identification", reference=reference, plots=True, progress=log)
    shutil.copy(files["toml"], out / "identification.toml")
    return load_identification(out / "identification.toml", allow_flagged=True), split


def tune_stage(plat, nominal, scenario: dict, reference, out: Path, log=print):
    """GA over lambda_d (Eqs. 19-20) when the scenario enables it; ``None`` otherwise."""
    tuning = scenario["tuning"]
    if not tuning["enabled"]:
        return None
    from . import tuning as ga
    return ga.reproduce_stage(plat, nominal, scenario, reference, out, log=log)


def evaluate_stage(plat, configs: dict, nominals: dict, design: dict, ref, tuned, log=print) -> dict:
    """SMC vs SMCSPO (:data:`RUNS`, :data:`DIAGNOSTIC_RUNS`, SMCSPO at the GA's lambda_d,
    and on the simulation plant :data:`SYMMETRIC_RUNS`) on both plants:
    ``{kind: PlantEvaluation}``."""
    runs = {**RUNS, **DIAGNOSTIC_RUNS}
    if tuned is not None:
        runs[GA_LABEL] = Run("smcspo", beta=design["beta"], lambda_d=tuned.best["lambda_d"])
    extra = {"simulation": SYMMETRIC_RUNS, "experiment": {}}
    return {kind: evaluate_plant(plat, cfg, nominals[kind], design, ref, runs={**runs, **extra[kind]},
                                 progress=log)
            for kind, cfg in configs.items()}


def landscape_stage(plat, nominals: dict, scenario: dict, ref, out: Path, tuned, log=print):
    """The GA fitness over a lambda_d grid with the sample delay 0 and 1, on both plants
    (each with its evaluation nominal model); returns the landscapes and the figure."""
    from .landscape import delay_landscapes, plot_landscapes
    from .tuning import PAPER_LAMBDAS, TuningSettings
    t, d = scenario["tuning"], scenario["design"]
    lambdas = np.linspace(t["lambda_min"], t["lambda_max"], 17)
    lands = []
    for kind, nominal in nominals.items():
        settings = TuningSettings(lambda_d=(t["lambda_min"], t["lambda_max"]), beta=d["beta"],
                                  eps_o=d["eps_o"], eps_s=d["eps_s"], seed=t["seed"], plant=kind,
                                  duration=float(ref.t[-1]), hold=ref.hold_duration,
                                  design_mode=d["mode"])
        lands += delay_landscapes(settings, lambdas, platform=plat, nominal=nominal, reference=ref)
    marks = dict(PAPER_LAMBDAS)
    if tuned is not None:
        marks["our GA"] = tuned.best["lambda_d"]
    if log:
        for ls in lands:
            log(f"  {ls.label}: best lambda_d {ls.best_lambda:.1f} rad/s, f = {ls.evaluation.fitness.max():.4g}")
    return lands, plot_landscapes(lands, out / "figures", marks=marks)


def run(out: str | Path = "results", config: str | Path | None = None, skip_tuning: bool = False,
        log=print) -> Path:
    """The whole pipeline; returns the path of ``report.html``."""
    t0 = time.perf_counter()
    say = log if log is not None else (lambda *_: None)
    out = Path(out)
    figs = out / "figures"
    scenario = load_scenario(config)
    if skip_tuning:
        scenario["tuning"]["enabled"] = False
    plat = Platform.from_urdf()
    sym = build_symbolic_model(plat)
    ref = paper_roll_translation(plat, **scenario["reference"])
    configs = plant_configs(scenario)
    say("1/5 identification (signal compression, simulation plant)")
    id_config = PlantConfig.for_evaluation("simulation", scenario["identification"]["delay_samples"])
    table, split = identify_stage(plat, sym, scenario, id_config, out, log)
    exp_cylinder = NominalCylinder.from_servo(configs["experiment"].hydraulics, basis="velocity")
    nominals = {"simulation": table.nominal, "experiment": linear_split(plat, sym, exp_cylinder).nominal}
    say(f"2/5 tuning (GA over lambda_d, {scenario['tuning']['plant']} plant)" if scenario["tuning"]["enabled"]
        else "2/5 tuning: skipped")
    tuned = tune_stage(plat, nominals[scenario["tuning"]["plant"]], scenario, ref, out, log)
    design = scenario["design"]
    say(f"3/5 evaluation: SMC vs SMCSPO, lambda_d = {design['lambda_d']:g}")
    evs = evaluate_stage(plat, configs, nominals, design, ref, tuned, log)
    sim, exp = evs["simulation"], evs["experiment"]
    say("4/5 fitness landscape over lambda_d, sample delay 0 and 1, both plants")
    lands, fl = landscape_stage(plat, nominals, scenario, ref, out, tuned, log)
    say("5/5 figures, tables, report")
    lam = design["lambda_d"]
    f3 = save(plot_fig3(lam), figs, "fig3_spo_vs_so")
    f4 = save(plot_fig4(lam), figs, "fig4_smc_vs_smcspo")
    f6 = fig6_reference(ref, figs)
    f7 = fig7_simulation(sim, figs)
    f8 = fig8_compensation(sim, figs)
    f9 = fig_experiment(exp, "SMC", 9, figs)
    f9f = fig_experiment(exp, "SMC filtered", 9, figs)
    f10 = fig_experiment(exp, "SMCSPO", 10, figs)
    f7e = fig7_simulation(exp, figs)
    rows = metrics_table([sim, exp])
    write_csv(rows, out / "tables" / "tracking.csv")
    t2 = [{"parameter": k, "paper": p, "ours": round(v, 4)} for (k, v), p in
          zip(table2_ratios(sim.gains["SMCSPO"]).items(), (60, 20, 2.58, 20, 20))]
    write_csv(t2, out / "tables" / "table2.csv")
    t1 = _table1_rows(out / "identification" / "table1.csv")
    hold, delay = ref.hold_duration, scenario["plant"]["delay_samples"]
    protocol = (f"Protocol: {hold:g} s hold at home under control before the {ref.t[-1]:g} s motion "
                f"(metrics over the motion only); both plants start at rest, unloaded; controller sample "
                f"delay {delay} on both plants.")
    sections = [
        section("Table 1: identification (signal compression, simulation plant)", "table1", tables=[t1],
                figures=sorted((out / "identification" / "figures").glob("leg1_*.png")),
                notes="Identified with the other legs held by stiff P-D loops; the analytic Eq. 25 split "
                      f"at home gives M_TL = {split.nominal.m_tl[0, 0]:.1f} kg, C_TL = "
                      f"{split.nominal.c_tl[0, 0]:.0f} N s/m; the identified M_TL is higher by the gravity "
                      "stiffness and the holding legs' compliance (see identification/comparison.md)."),
        section("Table 2: parameters (Eq. 18)", "table2", tables=[t2]),
        section("Fig. 3: SPO vs SO", "fig3", [f3]),
        section("Fig. 4: SMC vs SMCSPO", "fig4", [f4]),
        section("Fig. 6: reference trajectory", "fig6", [f6],
                notes="The paper gives the motion only as a plot; ours: roll 6 deg at 0.25 Hz, surge 5 cm "
                      f"at 0.2 Hz, heave 3 cm at 0.4 Hz, faded in over 1 s, after a {hold:g} s hold at home."),
        section("Fig. 7: simulation, SMCSPO", "fig7", [f7], [[r for r in rows if r["plant"] == "simulation"]],
                notes=protocol + " " + _direction_note(sim)),
        section("Fig. 8: perturbation compensation", "fig8", [f8]),
        section("Fig. 9: 'experiment', SMC", "fig9", [f9, f9f], [[r for r in rows if r["plant"] == "experiment"]],
                notes=protocol + " " + _chattering_note(exp)),
        section("Fig. 10: 'experiment', SMCSPO", "fig10", [f10, f7e], notes=_delay_note(sim, exp)),
        section("GA fitness over lambda_d, with and without the sample delay", None, [fl],
                notes="; ".join(f"{ls.label}: best lambda_d {ls.best_lambda:.1f} rad/s, f = "
                                f"{ls.evaluation.fitness.max():.4g}" for ls in lands) + "."),
    ]
    if tuned is not None:
        sections.insert(2, section(
            "GA tuning of lambda_d (Fig. 5, Eqs. 19-20)", None, [out / "tuning_convergence.png"],
            notes=f"{tuned.settings.generations} generations of {tuned.settings.population} on the "
                  f"{tuned.settings.plant} plant: best lambda_d = {tuned.best['lambda_d']:.2f} rad/s, "
                  f"f = {tuned.best_fitness:.4g} (paper: 500 generations, 21.43); S_e covers the motion "
                  "only. The landscape figure below shows the fitness over lambda_d."))
    anim = _animation(plat, exp, out)
    preamble = (f"stewart-dyn reproduce, {time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s. "
                "Simulation plant: multibody (Pinocchio-checked CasADi model) + Eq. 23 cylinders; "
                "'experiment' plant: the same multibody + servo-hydraulic cylinders, 20 um sensor noise, "
                "1 um resolution. " + protocol + (f" Animation: {anim.name}." if anim else ""))
    report = write_report(out / "report.html", "stewart-dyn: SMCSPO on a hydraulic Stewart platform",
                          sections, preamble)
    say(f"wrote {report} in {time.perf_counter() - t0:.0f} s")
    return report


def _direction_note(ev) -> str:
    """What the retraction column of the nominal model does (Eq. 23's direction)."""
    m = ev.metrics
    return (f"The plant retracts in {100 * m['SMCSPO']['retraction_fraction']:.0f} % of the motion's samples; "
            f"the controller's direction estimate agrees with the plant's in "
            f"{100 * m['SMCSPO']['direction_agreement']:.0f} %. With the identified retraction values the "
            f"SMCSPO error is {m['SMCSPO']['rms_error_mm']:.2f} mm RMS; with the expansion column in both "
            f"directions {m['SMCSPO expansion only']['rms_error_mm']:.2f} mm"
            + (f"; on a plant without the switch (symmetric valve) "
               f"{m['SMCSPO symmetric valve']['rms_error_mm']:.2f} mm: the bursts in (b), (c) and (e) at the "
               "reversals are the Eq. 23 switch, a step of the spool constant, and with it of the force that "
               "holds the weight, by the area ratio" if "SMCSPO symmetric valve" in m else "") + ".")


def _chattering_note(ev) -> str:
    """The SMC's chattering, attributed by the ideal-sensor and filtered-velocity runs."""
    m = ev.metrics
    tv = {k: m[k]["input_total_variation_V"] for k in ("SMC", "SMC ideal sensor", "SMC filtered", "SMCSPO")}
    return (f"Input total variation per leg: SMC (raw backward difference) {tv['SMC']:.0f} V; the same with "
            f"an ideal sensor (no noise, quantization or delay) {tv['SMC ideal sensor']:.0f} V, so the chattering "
            f"is not caused by sensor noise; with the filtered velocity estimate {tv['SMC filtered']:.0f} V "
            f"(RMS error {m['SMC filtered']['rms_error_mm']:.2f} mm against {m['SMC']['rms_error_mm']:.2f} mm raw): "
            f"the raw difference's high-frequency gain in the loop with the valve causes it. "
            f"SMCSPO: {tv['SMCSPO']:.0f} V, {m['SMCSPO']['rms_error_mm']:.2f} mm.")


def _delay_note(sim, exp) -> str:
    """The effect of the one-sample delay on SMCSPO's tracking, both plants."""
    parts = [f"{ev.plant} plant {ev.metrics['SMCSPO']['rms_error_mm']:.2f} mm RMS with the delay, "
             f"{ev.metrics['SMCSPO no delay']['rms_error_mm']:.2f} mm without" for ev in (sim, exp)]
    return ("SMCSPO and the sample delay: " + "; ".join(parts) + f"; experiment plant with an ideal sensor "
            f"{exp.metrics['SMCSPO ideal sensor']['rms_error_mm']:.2f} mm.")


def _table1_rows(path: Path) -> list[dict]:
    import csv
    with open(path) as fh:
        return list(csv.DictReader(fh))


def _animation(plat, evaluation, out: Path):
    """``animation.html`` of the experiment-plant SMCSPO run, if the viewer is installed."""
    try:
        from .viz import record_animation
    except ImportError:
        return None
    res = evaluation.results["SMCSPO"]
    return record_animation(plat, res.t, res.x[0, :, :6], out / "animation.html")


__all__ = ["run", "plant_configs", "identify_stage", "tune_stage", "evaluate_stage", "landscape_stage"]
