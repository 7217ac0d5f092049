"""``stewart-dyn reproduce``: identify -> (tune) -> evaluate -> report, into one folder.

Writes under ``out`` (default ``results/``): ``identification.toml`` and the Table 1 files
(``identification/``), ``tuning.toml`` (when the scenario enables the GA), the figures
(``figures/``, PNG and SVG), ``tables/*.csv`` and a self-contained ``report.html``.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path


from .config import load_scenario
from .control.design import table2_ratios
from .control.plots import plot_fig3, plot_fig4
from .evaluation import RUNS, evaluate_plant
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


def identify_stage(plat, sym, scenario: dict, out: Path, log=print):
    """Signal-compression identification of the simulation plant (Table 1)."""
    cfg, idn = PlantConfig.simulation(), scenario["identification"]
    design = ExperimentDesign(amplitude=1e-3 * idn["amplitude_mm"])
    ramp = 1e-3 * idn["ramp_mm_s"]
    factory = plant_respond_factory(plat, cfg, idn["kp"], ramp_speed=ramp, hold_gain=idn["hold_gain"],
                                    hold_damping=idn["hold_damping"], start_offset=0.5 * ramp * design.duration_s)
    split = linear_split(plat, sym, cfg.cylinder)
    reference = split.reference(idn["kp"])
    pid = identify_platform(factory, idn["kp"], spool_constants(cfg), design=design, ramp_speed=ramp,
                            options=FitOptions(loop="sampled"), system="simulation plant",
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
    say("1/4 identification (signal compression, simulation plant)")
    table, split = identify_stage(plat, sym, scenario, out, log)
    exp_cfg = PlantConfig.experiment()
    exp_nominal = linear_split(plat, sym, NominalCylinder.from_servo(exp_cfg.hydraulics, basis="velocity")).nominal
    nominals = {"simulation": table.nominal, "experiment": exp_nominal}
    say(f"2/4 tuning (GA over lambda_d, {scenario['tuning']['plant']} plant)")
    tuned = tune_stage(plat, nominals[scenario["tuning"]["plant"]], scenario, ref, out, log)
    design = scenario["design"]
    say(f"3/4 evaluation: SMC vs SMCSPO, lambda_d = {design['lambda_d']:g}")
    sim = evaluate_plant(plat, PlantConfig.simulation(), table.nominal, design, ref, progress=log)
    exp = evaluate_plant(plat, exp_cfg, exp_nominal, design, ref, progress=log)
    if tuned is not None:
        ga_design = {**design, "lambda_d": tuned.best["lambda_d"]}
        ga_runs = {f"SMCSPO, GA lambda_d = {tuned.best['lambda_d']:.2f}": ("smcspo", design["beta"])}
        for ev, cfg, nominal in ((sim, PlantConfig.simulation(), table.nominal), (exp, exp_cfg, exp_nominal)):
            extra = evaluate_plant(plat, cfg, nominal, ga_design, ref, runs=ga_runs, progress=log)
            ev.results.update(extra.results)
            ev.metrics.update(extra.metrics)
            ev.gains.update(extra.gains)
    say("4/4 figures, tables, report")
    lam = design["lambda_d"]
    f3 = save(plot_fig3(lam), figs, "fig3_spo_vs_so")
    f4 = save(plot_fig4(lam), figs, "fig4_smc_vs_smcspo")
    f6 = fig6_reference(ref, figs)
    f7 = fig7_simulation(sim, figs)
    f8 = fig8_compensation(sim, figs)
    f9 = fig_experiment(exp, "SMC", 9, figs)
    f10 = fig_experiment(exp, "SMCSPO", 10, figs)
    f7e = fig7_simulation(exp, figs)
    rows = metrics_table([sim, exp])
    write_csv(rows, out / "tables" / "tracking.csv")
    t2 = [{"parameter": k, "paper": p, "ours": round(v, 4)} for (k, v), p in
          zip(table2_ratios(sim.gains["SMCSPO"]).items(), (60, 20, 2.58, 20, 20))]
    write_csv(t2, out / "tables" / "table2.csv")
    t1 = _table1_rows(out / "identification" / "table1.csv")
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
                      "at 0.2 Hz, heave 3 cm at 0.4 Hz, faded in over 1 s."),
        section("Fig. 7: simulation, SMCSPO", "fig7", [f7], [[r for r in rows if r["plant"] == "simulation"]]),
        section("Fig. 8: perturbation compensation", "fig8", [f8]),
        section("Fig. 9: 'experiment', SMC", "fig9", [f9], [[r for r in rows if r["plant"] == "experiment"]]),
        section("Fig. 10: 'experiment', SMCSPO", "fig10", [f10, f7e]),
    ]
    if tuned is not None:
        sections.insert(2, section(
            "GA tuning of lambda_d (Fig. 5, Eqs. 19-20)", None, [out / "tuning_convergence.png"],
            notes=f"{tuned.settings.generations} generations of {tuned.settings.population} on the "
                  f"{tuned.settings.plant} plant: best lambda_d = {tuned.best['lambda_d']:.2f} rad/s, "
                  f"f = {tuned.best_fitness:.4g} (paper: 500 generations, 21.43). On the simulation "
                  "plant the fitness keeps rising up to the sampling limit lambda_d dt = 0.5; the noisy, "
                  "delayed experiment plant has an interior optimum."))
    anim = _animation(plat, exp, out)
    preamble = (f"stewart-dyn reproduce, {time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s. "
                "Simulation plant: multibody (Pinocchio-checked CasADi model) + Eq. 23 cylinders; "
                "'experiment' plant: the same multibody + servo-hydraulic cylinders, 20 um sensor noise, "
                "1 um resolution, one-sample delay." + (f" Animation: {anim.name}." if anim else ""))
    report = write_report(out / "report.html", "stewart-dyn: SMCSPO on a hydraulic Stewart platform",
                          sections, preamble)
    say(f"wrote {report} in {time.perf_counter() - t0:.0f} s")
    return report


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


__all__ = ["run", "identify_stage", "tune_stage"]
