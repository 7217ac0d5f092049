"""The figures, tables and ``report.html`` of ``stewart-dyn reproduce`` from its results.

Every sentence that states a measured number is built here from the results of the run
(:class:`PipelineResults`), so the report can never disagree with the run that wrote it.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.deadband import valve_deadband_v
from ..control.design import table2_ratios
from ..control.frequency import crossover_frequencies
from ..control.plots import plot_fig3, plot_fig4
from ..core.atomic import atomic_write_text
from ..core.options import PlantKind
from ..identification.testsystems import TABLE1
from ..model.trajectory import LegReference
from ..scenario.sections import Scenario
from ..sim.metrics import TRANSIENT_WINDOW
from ..sim.plant_config import PlantConfig
from ..tuning.landscape import optimum_vs_noise
from .evaluation import SERVO_RIG, PlantEvaluation
from .evaluation_notes import (
    chattering_note,
    compensation_note,
    delay_note,
    design_note,
    direction_note,
    display_rows,
    ga_robustness_note,
    gravity_note,
    lap_note,
    robustness_note,
    servo_note,
    spread_note,
    verdict_note,
    verdict_row,
)
from .figures import (
    common_limits,
    fig6_reference,
    fig7_simulation,
    fig8_compensation,
    fig_experiment,
    metrics_table,
    save,
    write_csv,
)
from .readme_summary import summary_markdown
from .report import section, write_report
from .robustness.stage import report_section

#: Table 2 as printed (k1/eps_o, k2/k1, alpha3, K/eps_s, c).
TABLE2 = (60, 20, 2.58, 20, 20)


@dataclass
class Landscapes:
    """What :func:`landscape_stage` measured (all with the paper GA's settings unless named):
    the delay landscapes of both plants, the noise-seed landscapes of the tuning plant, its
    landscapes for both designs and every objective, over the sensor noise for Eq. 19 and the
    measured error with input activity, scipy's optimum, the figures."""

    delay: list
    seeds: list
    objectives: list
    scipy: tuple[float, float, int]
    figures: dict[str, Path]
    noise: dict[str, list] = dataclasses.field(default_factory=dict)

    def sweep_best(self) -> float:
        """The grid's best lambda_d (rad/s) of the seed-mean fitness."""
        f = np.mean([ls.evaluation.fitness for ls in self.seeds], axis=0)
        return float(self.seeds[0].lambdas[int(np.argmax(f))])


@dataclass
class PipelineResults:
    """What the stages of :func:`stewart_dyn.studies.reproduce.run` produced."""
    scenario: Scenario
    reference: LegReference
    splits: dict
    evaluations: dict[str, PlantEvaluation]
    tuned: dict
    landscapes: Landscapes
    offsets: dict[str, PlantEvaluation]
    nominals: dict
    extra_sections: list[str] = dataclasses.field(default_factory=list)


def table1_rows(path: Path, plant: PlantKind) -> list[dict]:
    """Table 1 compact for ``plant``: per cylinder and direction the paper's omega_n, zeta,
    M_TL, C_TL, ours (from the campaign's ``table1.csv``) and the relative differences (%);
    a fit that identified nothing shows as "not identified (reason)"."""
    with open(path) as fh:
        ours = list(csv.DictReader(fh))
    rows = []
    for r in ours:
        paper = TABLE1[(int(r["leg"]), r["direction"])]
        row = {"plant": plant, "cylinder": int(r["leg"]), "direction": r["direction"],
               "paper omega_n, zeta": f"{paper[0]:g}, {paper[1]:g}",
               "paper M_TL, C_TL": f"{paper[2]:g}, {paper[3]:g}"}
        if r.get("identified") == "False":
            rows.append(row | {"ours omega_n, zeta": f"not identified ({r['reason']})", "ours M_TL, C_TL": "-",
                               "diff omega_n / zeta / M_TL / C_TL (%)": "-", "fit": r["flags"]})
            continue
        mine = [float(r[k]) for k in ("omega_n_rad_s", "zeta", "m_tl_kg", "c_tl_n_s_m")]
        rows.append(row | {"ours omega_n, zeta": f"{mine[0]:.2f}, {mine[1]:.3f}",
                           "ours M_TL, C_TL": f"{mine[2]:.1f}, {mine[3]:.0f}",
                           "diff omega_n / zeta / M_TL / C_TL (%)": " / ".join(
                               f"{100 * (m / p - 1):+.0f}" for m, p in zip(mine, paper)),
                           "fit": r["flags"] or "ok"})
    return rows


def table1_section(results: "PipelineResults", out: Path) -> str:
    """Table 1 of both plants beside the paper's, with leg 1's fits as figures."""
    sim, exp = results.splits["simulation"].nominal, results.splits["experiment"].nominal
    idn = results.scenario.identification
    figures = [(png, f"Leg 1, {kind} plant, {png.stem.split('_')[1]}: compressed response and fit")
               for kind in ("simulation", "experiment")
               for png in sorted((out / "identification" / kind / "figures").glob("leg1_*.png"))]
    return section(
        "Table 1: identification (signal compression, both plants)", "table1",
        tables=[table1_rows(out / "identification" / kind / "table1.csv", kind) for kind in ("simulation", "experiment")],
        figures=[f for f, _ in figures],
        notes=(f"Both plants identified as the paper did: a digital P loop on the cylinder under test "
               f"({idn.kp:g} V/m simulation, {idn.experiment_kp:g} V/m experiment), the other legs held by "
               f"their own loops, the platform ramping in the direction under test, the TSP response fitted by "
               f"the sampled-loop 2nd-order model. The experiment plant's P loop is second order because of its "
               f"pilot-operated proportional valve (main-stage pole 22 1/s; hydraulics/valves.py). These are the "
               f"nominal models of controller design, GA and evaluation. The analytic Eq. 25 splits at home: "
               f"M_TL = {sim.m_tl[0, 0]:.1f} kg, C_TL = {sim.c_tl[0, 0]:.0f} N s/m (simulation), "
               f"{exp.m_tl[0, 0]:.1f} kg, {exp.c_tl[0, 0]:.0f} N s/m (experiment, the Eq. 23 cylinder matched to "
               f"the valve's no-load velocity); M_TL = K/(g omega_n^2) with the fitted static gain g takes the "
               f"gravity stiffness out; the rest is the holding legs' compliance and, on the experiment plant, "
               f"the valve's pilot stage and the oil's compliance (identification/<plant>/comparison.md)."),
        captions=[c for _, c in figures])


def _protocol(results: PipelineResults) -> str:
    ref, delay = results.reference, results.scenario.plant.delay.describe()
    design = results.scenario.design
    return (f"Protocol: {ref.hold_duration:g} s hold at home under control before the {ref.t[-1]:g} s "
            f"motion (metrics over the motion only); both plants start at rest, unloaded; loop "
            f"delay ({delay}) on both plants; design '{design.mode}' at lambda_d = "
            f"{design.lambda_d:g} rad/s, eps_o = {design.eps_o:g} m, eps_s = {design.eps_s:g} m/s.")


def offset_rows(offsets: dict[str, PlantEvaluation]) -> list[dict]:
    """The start 40 mm low, medians over the noise seeds: the transient without its initial
    offset (overshoot after the first zero crossing, peak after the first
    :data:`~stewart_dyn.sim.metrics.TRANSIENT_WINDOW` s, settling time to 1 mm), the saturation
    activity and the robustness condition of the SMCSPO designs."""
    return [{"plant": kind, "controller": label, "overshoot_mm": round(m["overshoot_mm"], 2),
             f"peak_after_{TRANSIENT_WINDOW:g}s_mm": round(m["peak_after_window_mm"], 3),
             "settling_time_1mm_s": round(m["settling_s"], 2),
             "observer_saturated": round(m["observer_saturated"], 3),
             "controller_saturated": round(m["controller_saturated"], 3),
             "input_total_variation_V": round(m["input_total_variation_V"], 2),
             "robust_condition": m["robust_condition"]}
            for kind, ev in offsets.items() for label, m in ev.metrics.items()]


def landscape_note(lands, tuned: dict) -> str:
    """Where the optima of the GA, the sweep and scipy lie, and what moves them."""
    parts = [f"{ls.label}: best {ls.best_lambda:.1f} rad/s (f = {ls.evaluation.fitness.max():.4g})"
             for ls in lands.delay + lands.objectives]
    ga = "".join(f"{label} {r.best['lambda_d']:.2f} rad/s, " for label, r in tuned.items())
    noise = []
    for objective, group in lands.noise.items():
        trend = optimum_vs_noise(group)
        sigmas, bests = np.asarray(trend["noise_std"]), np.asarray(trend["best_lambda"])
        levels = ", ".join(f"{1e6 * sd:g} um: {lam:.1f}" for sd, lam in zip(sigmas, bests))
        noise.append(f"{objective} objective, best lambda_d by sensor noise {levels} rad/s "
                     f"(lambda* ~ sigma^-{trend['exponent']:.2f})")
    return (f"Optima: {ga}seed-mean sweep {lands.sweep_best():.1f} rad/s, scipy bounded {lands.scipy[0]:.2f} rad/s "
            f"(f = {lands.scipy[1]:.4g}, {lands.scipy[2]} evaluations). " + "; ".join(parts) + ". "
            + "; ".join(noise) + ".")


def limit_rows(limits: dict) -> list[dict]:
    """The stable lambda_d limits of :func:`~stewart_dyn.control.stability.limit_table` as rows."""
    return [{"loop delay (periods)": float(d), **{label: round(float(v[i]), 1) for label, v in limits.items()
                                                  if label != "delay"}}
            for i, d in enumerate(limits["delay"])]


def design_section(figures: list[Path], regions: list[dict], limits: dict) -> str:
    """The Eq. 18 designs: closed-loop poles against lambda_d, the stable lambda_d limit against
    the loop delay and the regions of attraction."""
    at_one = {label: float(v[list(limits["delay"]).index(1.0)]) for label, v in limits.items()
              if label != "delay" and 1.0 in list(limits["delay"])}
    one = "; ".join(f"{label} {value:.1f} rad/s" for label, value in at_one.items())
    return section("Eq. 18 designs: closed-loop poles, the stable range with the delay, the region of attraction",
                   None, figures, tables=[limit_rows(limits), regions],
                   notes="First figure: the slowest pole of the sampled SMCSPO loop (nominal leg with d = C_TL/M_TL) "
                         "against lambda_d. The paper's design leaves the damping coupling of the decoupling out of "
                         "Eq. 18: its slowest pole is near -3.5 rad/s at lambda_d = 20; the compensated design moves it "
                         "to about -9 rad/s (five poles placed at one point spread when sampled at 100 Hz). Second "
                         "figure and first table: the largest lambda_d at which the sampled nominal loop (identified "
                         "experiment model, leg 1) is stable, spectral radius < 1, against the loop delay (for a linear "
                         "loop the limit does not depend on whether the delay sits on the command or the reading; "
                         f"control.stability). At the default one period: {one}; the GA searches up to 0.75 of its "
                         "design's limit (tuning.runner.within_stable_range). Second table: the largest initial "
                         "position error (in eps_o) and perturbation step (in the step that keeps the linear observer "
                         "in its layer) from which the saturated SPO converges within 10 s "
                         "(control.analysis.region_of_attraction; 1e4 = the search limit).")


def robustness_sections(result) -> list[str]:
    """The Monte-Carlo study's section (none when the stage was disabled)."""
    if result is None:
        return []
    return [report_section(result)]


def pareto_section(pareto) -> list[str]:
    """The two-objective front (none when the stage was disabled)."""
    if pareto is None:
        return []
    result, png, marks = pareto
    best, calm = result.F[0], result.F[-1]
    names = result.names
    x_best = ", ".join(f"{n} {v:.3g}" for n, v in zip(names, result.X[0]))
    x_calm = ", ".join(f"{n} {v:.3g}" for n, v in zip(names, result.X[-1]))
    marked = "; ".join(f"{k}: {1e3 * rms:.3f} mm, {tv:.2f} V" for k, (rms, tv) in marks.items())
    return [section("Beyond the paper: two objectives over four design variables (NSGA-II)", None, [png],
                    notes=f"{result.settings.plant} plant, {len(result.F_all)} designs evaluated in "
                          f"{result.seconds:.0f} s; front of {len(result.F)} points from {1e3 * best[0]:.3f} mm RMS "
                          f"/ {best[1]:.2f} V ({x_best}) to {1e3 * calm[0]:.3f} mm / {calm[1]:.2f} V ({x_calm}). "
                          f"Marked: {marked}. Input total variation is mean per leg over the motion.")]


def frequency_note(lambda_d: float) -> dict[str, str]:
    """Figs. 3-4 measured: the crossovers and the mid-band gap (Sect. 3.2's numbers)."""
    c = crossover_frequencies(lambda_d)
    return {"fig3": f"SPO beats SO up to omega/lambda_d = {c['spo_vs_so_x1'] / lambda_d:.3f} in x~1 "
                    f"(paper: about 0.4) and {c['spo_vs_so_x2'] / lambda_d:.3f} in x~2.",
            "fig4": f"SMCSPO beats SMC up to omega/lambda_d = {c['smcspo_vs_smc_s'] / lambda_d:.4f} "
                    f"(paper: 0.1); mid-band gap {c['smcspo_vs_smc_max_gap_db']:.1f} dB at "
                    f"{c['smcspo_vs_smc_max_gap_at'] / lambda_d:.2f} lambda_d (paper: about 10 dB)."}


def _figures(results: PipelineResults, figs: Path) -> dict[str, Path]:
    lam = results.scenario.design.lambda_d
    sim, exp = results.evaluations["simulation"], results.evaluations["experiment"]
    shared = common_limits(exp, ["SMC", "SMC filtered", "SMCSPO"])
    out = {"f3": save(plot_fig3(lam), figs, "fig3_spo_vs_so"), "f4": save(plot_fig4(lam), figs, "fig4_smc_vs_smcspo"),
           "f6": fig6_reference(results.reference, figs), "f7": fig7_simulation(sim, figs),
           "f8": fig8_compensation(sim, figs), "f9": fig_experiment(exp, "SMC", 9, figs, shared),
           "f9f": fig_experiment(exp, "SMC filtered", 9, figs, shared),
           "f10": fig_experiment(exp, "SMCSPO", 10, figs, shared), "f7e": fig7_simulation(exp, figs)}
    servo = results.evaluations.get(SERVO_RIG)
    if servo is not None:
        out["f9s"] = fig_experiment(servo, "SMC", 9, figs)
    return out


def write_pipeline_report(plat, results: PipelineResults, out: Path, seconds: float) -> Path:
    """Figures, ``tables/*.csv`` and ``report.html`` under ``out``; returns the report path."""
    f = _figures(results, out / "figures")
    evs, lands, tuned = results.evaluations, results.landscapes, results.tuned
    sim, exp = evs["simulation"], evs["experiment"]
    rows = metrics_table(list(evs.values()))
    servo = evs.get(SERVO_RIG)
    servo_rows = [r for r in rows if servo is not None and r["plant"] == servo.plant]
    write_csv(rows, out / "tables" / "tracking.csv")
    ours, paper = table2_ratios(sim.gains["SMCSPO"]), table2_ratios(sim.gains["SMCSPO paper design"])
    t2 = [{"parameter": k, "paper": p, "ours, paper design": round(paper[k], 4),
           "ours, compensated design (simulation nominal)": round(v, 4)}
          for (k, v), p in zip(ours.items(), TABLE2)]
    write_csv(t2, out / "tables" / "table2.csv")
    off = offset_rows(results.offsets)
    write_csv(off, out / "tables" / "offset_start.csv")
    protocol = _protocol(results)
    exp_config = PlantConfig.for_evaluation("experiment", valve=results.scenario.plant.valve)
    exp_dt, hyd = exp_config.control_dt, exp_config.hydraulics
    plants = {"simulation": sim, "experiment": exp}
    freq = frequency_note(results.scenario.design.lambda_d)
    verdict = [verdict_row(ev) for ev in evs.values()]
    write_csv(verdict, out / "tables" / "verdict.csv")
    atomic_write_text(out / "README_summary.md", summary_markdown(verdict))   # the README's generated block
    sections = [
        section("Verdict: SMC vs SMCSPO on each plant", None, tables=[verdict], notes=verdict_note(verdict)),
        table1_section(results, out),
        section("Table 2: parameters (Eq. 18)", "table2", tables=[t2],
                notes="k1/eps_o and k2/k1 are the linear gains L1 = k1/eps_o + alpha1 and L2/L1; the compensated "
                      "design places the observer poles with the nominal damping and puts half of L1, L2 "
                      "into alpha1, alpha2."),
        section("Fig. 3: SPO vs SO", "fig3", [f["f3"]], notes=freq["fig3"],
                captions=["Fig. 3 (ours): |x~1/Psi|, |x~2/Psi| of SPO and SO, |Psi^/Psi| of the SPO"]),
        section("Fig. 4: SMC vs SMCSPO", "fig4", [f["f4"]], notes=freq["fig4"],
                captions=["Fig. 4 (ours): |s/Psi| of SMC and SMCSPO"]),
        section("Fig. 6: reference trajectory", "fig6", [f["f6"]],
                notes="The paper gives the motion only as a plot; ours: roll 6 deg at 0.25 Hz, surge 5 cm "
                      f"at 0.2 Hz, heave 3 cm at 0.4 Hz, faded in over 1 s, after a "
                      f"{results.reference.hold_duration:g} s hold at home; leg excursions up to "
                      f"{1e3 * abs(results.reference.position[0] - results.reference.position[0, 0]).max():.0f} mm, "
                      f"rates up to {1e3 * abs(results.reference.velocity[0]).max():.0f} mm/s.",
                captions=["Fig. 6 (ours): leg-length and leg-rate references of the six cylinders"]),
        section("Fig. 7: simulation, SMCSPO", "fig7", [f["f7"]], [display_rows(rows, "simulation")],
                notes=protocol + " " + spread_note(plants) + " " + gravity_note(sim) + " " + direction_note(sim)
                + " " + design_note(plants) + " " + robustness_note(plants),
                captions=["Fig. 7 (ours): SMCSPO on the simulation plant: errors, input, Psi^ against the "
                          "actual Psi, s^ (table: every run on this plant)"]),
        section("Fig. 8: perturbation compensation", "fig8", [f["f8"]], notes=compensation_note(sim),
                captions=["Fig. 8 (ours): leg 1 error and input with beta = 1 and beta = 0"]),
        section("Fig. 9: 'experiment', SMC", "fig9", [f["f9"], f["f9f"], *([f["f9s"]] if "f9s" in f else [])],
                [display_rows(rows, "experiment"), *([display_rows(servo_rows, SERVO_RIG)] if servo_rows else [])],
                notes=protocol + " " + chattering_note(exp) + " " + gravity_note(exp) + " " + direction_note(exp)
                + " " + lap_note(exp, hyd.valve_overlap, valve_deadband_v(hyd)) + (" " + servo_note(servo) if servo else ""),
                captions=["Fig. 9 (ours): SMC with the raw backward-difference velocity (proportional-valve rig)",
                          "Fig. 9 (ours, practitioner's baseline): SMC with the filtered velocity",
                          "Fig. 9 (ours, second rig): SMC with the raw difference and an 80 Hz servo valve: "
                          "it chatters, as in the paper's Fig. 9"]),
        section("Fig. 10: 'experiment', SMCSPO", "fig10", [f["f10"], f["f7e"]],
                notes=delay_note(plants, results.scenario.plant.delay_samples, exp_dt),
                captions=["Fig. 10 (ours): SMCSPO on the experiment plant",
                          "Fig. 7's panels for the experiment plant's SMCSPO run"]),
        section("GA fitness over lambda_d: noise seeds, loop delay, objective, sensor noise", None,
                [lands.figures["seeds"], lands.figures["delay"], lands.figures["objectives"], lands.figures["noise"]],
                notes=landscape_note(lands, tuned)),
        section("A start 40 mm below home: where the sliding-mode terms act", None, tables=[off],
                notes="Both plants released 40 mm low in heave and held at home; medians over the noise seeds. "
                      "The transient's metrics leave the initial 40 mm out: the overshoot is the largest error "
                      "after each leg's first zero crossing, the residual peak the largest error after "
                      f"{TRANSIENT_WINDOW:g} s, the settling time the last exit from 1 mm; the fractions of samples "
                      "in which the observer (|x~1| >= eps_o) and controller (|s^| >= eps_s) saturations act; "
                      "robust_condition 0: the design violates K >= k1^2/eps_o (Section 3.1)."),
        *results.extra_sections,
    ]
    for k, (label, result) in enumerate(tuned.items()):
        st = result.settings
        png = out / ("tuning_convergence.png" if label == "paper GA" else "tuning_project/tuning_convergence.png")
        sections.insert(3 + k, section(
            f"{label}: tuning of lambda_d (Fig. 5, Eqs. 19-20)", "fig5", [png],
            notes=f"{st.generations} generations of {st.population} on the {st.plant} plant over "
                  f"[{st.lambda_d[0]:g}, {st.lambda_d[1]:.1f}] rad/s, {st.design_mode} design, {st.objective} "
                  f"objective: best lambda_d = {result.best['lambda_d']:.2f} rad/s, f = {result.best_fitness:.4g} "
                  "(paper: 500 generations, 21.43); S_e covers the motion only. "
                  + ga_robustness_note(evs.get(st.plant), f"SMCSPO {label}")))
    anim = _animation(plat, exp, out)
    preamble = (f"stewart-dyn reproduce, {time.strftime('%Y-%m-%d %H:%M')}, {seconds:.0f} s. "
                "Simulation plant: multibody (Pinocchio-checked CasADi model) + the paper's linear Eq. 26 cylinders; "
                f"'experiment' plant: the same multibody + valve-driven cylinders ({results.scenario.plant.valve} "
                "valve: spool, orifices, chamber pressures, friction, end stops), 20 um sensor noise, "
                "1 um resolution. Both plants' nominal models come from their identification. " + protocol)
    links = {"Animation of the experiment-plant SMCSPO run (meshcat)": anim.name} if anim else {}
    return write_report(out / "report.html", "stewart-dyn: SMCSPO on a hydraulic Stewart platform",
                        sections, preamble, links=links)


def _animation(plat, evaluation: PlantEvaluation, out: Path):
    """``animation.html`` of the experiment-plant SMCSPO run, if the viewer is installed."""
    try:
        from ..viz import record_animation  # optional: the animation needs meshcat ([viz])
    except ImportError:
        return None
    res = evaluation.results["SMCSPO"]
    return record_animation(plat, res.t, res.x[0, :, :6], out / "animation.html")


__all__ = ["PipelineResults", "write_pipeline_report", "design_section", "pareto_section", "robustness_sections"]
