"""Figures, tables and the report section of the Monte-Carlo study.

* ``robustness_box``: box plots of RMS error, peak error and input total variation per
  controller, one column per scenario (log scales: the raw-difference SMC chatters);
* ``robustness_cdf``: empirical CDFs of the RMS and peak errors, the failure thresholds
  marked;
* ``robustness_drivers``: each plant's RMS error against its drawn null bias, hysteresis,
  pump flow, supply pressure and payload (with rank correlations);
* ``tables/robustness_summary.csv`` (medians, 90 % quantiles, failure rates) and
  ``tables/robustness_plants.csv`` (every plant's metrics per controller and scenario).

PNG and SVG, written atomically (:func:`stewart_dyn.studies.figures.save`).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from ...core.atomic import atomic_write_text
from ...sim.metrics import percentiles
from ..figures import save
from ..report import section
from .disturbance import EVENTS, event_label
from .study import StudyResult

LABELS = {"rms_mm": "RMS leg error over the motion (mm)", "peak_mm": "peak leg error (mm)",
          "tv_V": "input total variation per leg (V)"}
DRIVERS = {"max_abs_null_bias": "max |null bias| over the legs (-)",
           "max_hysteresis": "max hysteresis band over the legs (-)",
           "pump_flow_l_min": "pump flow limit (L/min)", "supply_pressure_scale": "supply pressure / nominal (-)",
           "payload_scale": "payload mass / nominal (-)",
           "m_tl_scale_mean": "controller M_TL / nominal, leg mean (-)",
           "flow_gain_mean": "valve flow gain / nominal, leg mean (-)",
           "coulomb_friction_mean": "Coulomb friction / nominal, leg mean (-)"}
#: The disturbance windows' metrics of every plant in ``robustness_plants.csv``.
PLANT_WINDOW_METRICS = tuple(f"{e}_{m}" for e in EVENTS for m in ("peak_mm", "iae_mm_s", "recovery_s"))
SCENARIO_TITLES = {"fig6": "Fig. 6 motion", "disturbance": "Fig. 6 motion + payload step + leg-force pulse"}


def plot_boxes(result: StudyResult, out: Path, name: str = "robustness_box") -> Path:
    """Box plots (whiskers 5-95 %, outliers shown) of the three metrics; returns the PNG."""
    import matplotlib.pyplot as plt  # matplotlib on first plot: the numerical layers import without it

    ns = len(result.scenarios)
    fig, axes = plt.subplots(3, ns, figsize=(5.2 * ns, 9.5), squeeze=False, sharey="row")
    for c, scenario in enumerate(result.scenarios):
        for r, metric in enumerate(("rms_mm", "peak_mm", "tv_V")):
            ax = axes[r, c]
            data = [result.metrics[(run, scenario)][metric] for run in result.runs]
            ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(result.runs) + 1), result.runs, rotation=20, fontsize=8, ha="right")
            _log_axis(ax.yaxis)
            ax.grid(alpha=0.3, which="both")
            if c == 0:
                ax.set_ylabel(LABELS[metric], fontsize=9)
            if metric == "rms_mm":
                ax.axhline(result.failure_rms_mm, color="C3", ls="--", lw=1,
                           label=f"failure threshold {result.failure_rms_mm:g} mm")
                ax.legend(fontsize=7, loc="upper right")
                ax.set_title(f"{SCENARIO_TITLES[scenario]}\n{result.plants.n} drawn plants", fontsize=10)
            if metric == "peak_mm":
                ax.axhline(result.failure_peak_mm, color="C3", ls="--", lw=1,
                           label=f"failure threshold {result.failure_peak_mm:g} mm")
                ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("SMC vs SMCSPO over drawn experiment plants (boxes: quartiles, whiskers: 5-95 %)", fontsize=11)
    return save(fig, out, name)


def plot_cdfs(result: StudyResult, out: Path, name: str = "robustness_cdf") -> Path:
    """Empirical CDFs of the RMS and peak errors per controller and scenario; returns the PNG."""
    import matplotlib.pyplot as plt  # matplotlib on first plot: the numerical layers import without it

    ns = len(result.scenarios)
    fig, axes = plt.subplots(2, ns, figsize=(5.2 * ns, 7.5), squeeze=False, sharex="row")
    for c, scenario in enumerate(result.scenarios):
        for r, metric in enumerate(("rms_mm", "peak_mm")):
            ax = axes[r, c]
            for k, run in enumerate(result.runs):
                v = np.sort(result.metrics[(run, scenario)][metric])
                ax.step(v, np.arange(1, len(v) + 1) / len(v), where="post", color=f"C{k}", label=run)
            ax.axvline(result.failure_rms_mm if metric == "rms_mm" else result.failure_peak_mm,
                       color="C3", ls="--", lw=1)
            if metric == "rms_mm":
                ax.set_title(SCENARIO_TITLES[scenario], fontsize=10)
            _log_axis(ax.xaxis)
            ax.set_xlabel(LABELS[metric], fontsize=9)
            ax.set_ylabel("fraction of plants")
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Empirical CDFs over {result.plants.n} drawn plants (dashed: failure threshold)", fontsize=11)
    return save(fig, out, name)


def _log_axis(axis: Any) -> None:
    """A log scale with plain-number tick labels: every decade, and 2 and 5 between (labels on
    the other minor ticks crowd each other below a decade's end)."""
    from matplotlib.ticker import FuncFormatter  # matplotlib on first plot: the numerical layers import without it
    if axis.axis_name == "y":
        axis.axes.set_yscale("log")
    else:
        axis.axes.set_xscale("log")
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(lambda v, _pos: f"{v:g}" if _mantissa(v) in (2, 5) else ""))


def _mantissa(v: float) -> int:
    """The leading digit of a tick value ``v > 0`` (2 for 0.2, 20, 2000)."""
    return int(round(v / 10.0 ** math.floor(math.log10(v)))) if v > 0 else 0


def plot_drivers(result: StudyResult, out: Path, run: str | None = None, name: str = "robustness_drivers") -> Path:
    """Each plant's RMS error (Fig. 6 motion) against the drawn quantities that could drive it,
    for ``run`` (default: the first SMCSPO run) and the raw SMC; returns the PNG."""
    import matplotlib.pyplot as plt  # matplotlib on first plot: the numerical layers import without it
    from matplotlib.ticker import MaxNLocator  # matplotlib on first plot: the numerical layers import without it

    run = run or next(r for r in result.runs if r.startswith("SMCSPO"))
    rows = plant_rows(result)
    cols = -(-len(DRIVERS) // 2)
    fig, axes = plt.subplots(2, cols, figsize=(3.75 * cols, 7), sharey=True)
    axes = axes.ravel()
    for ax, (key, label) in zip(axes, DRIVERS.items()):
        x = np.array([r[key] for r in rows])
        for k, name_run in enumerate((run, result.runs[0])):
            y = result.metrics[(name_run, result.scenarios[0])]["rms_mm"]
            rho = np.corrcoef(np.argsort(np.argsort(x)), np.argsort(np.argsort(y)))[0, 1]
            ax.plot(x, y, "o", ms=3, color=f"C{k}", alpha=0.7, label=f"{name_run} (rank corr. {rho:+.2f})")
        ax.set_xlabel(label, fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        _log_axis(ax.yaxis)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6, loc="upper left")
    for ax in axes[::cols]:
        ax.set_ylabel("RMS leg error, Fig. 6 motion (mm)", fontsize=9)
    fig.suptitle("What drives the error: each plant's RMS error against its drawn quantities", fontsize=10)
    return save(fig, out, name)


def _csv(rows: list[dict], path: Path) -> Path:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, buf.getvalue())


def plant_rows(result: StudyResult) -> list[dict]:
    """One row per plant: its headline draws and each controller's metrics per scenario."""
    d = result.plants.drawn
    rows = []
    for k in range(result.plants.n):
        row: dict[str, Any] = {"plant": k,
                               "max_abs_null_bias": float(np.abs(d["leg.null_bias"][k]).max()),
                               "max_hysteresis": float(np.max(d["leg.hysteresis"][k])),
                               "supply_pressure_scale": float(d["plant.supply_pressure"][k]),
                               "pump_flow_l_min": 6e4 * float(d["plant.pump_flow"][k]),
                               "payload_scale": float(d["plant.payload_mass"][k]),
                               "m_tl_scale_mean": float(np.mean(result.plants.m_tl_scale[k])),
                               "c_tl_scale_mean": float(np.mean(result.plants.c_tl_scale[k])),
                               "flow_gain_mean": float(np.mean(d["leg.flow_gain"][k])),
                               "coulomb_friction_mean": float(np.mean(d["leg.coulomb_friction"][k]))}
        for (run, scenario), m in result.metrics.items():
            names = ("rms_mm", "peak_mm", "tv_V", "status", "robust_condition") + (
                PLANT_WINDOW_METRICS if scenario == "disturbance" else ())
            for metric in names:
                row[f"{scenario}:{run}:{metric}"] = float(m[metric][k]) if metric in m else float("nan")
        rows.append(row)
    return rows


def write_outputs(result: StudyResult, out: str | Path) -> dict[str, Path]:
    """Figures under ``out/figures``, tables under ``out/tables``; returns the paths."""
    out = Path(out)
    summary = [{k: round(v, 4) if isinstance(v, float) else v for k, v in r.items()} for r in result.summary()]
    return {"box": plot_boxes(result, out / "figures"), "cdf": plot_cdfs(result, out / "figures"),
            "drivers": plot_drivers(result, out / "figures"),
            "summary": _csv(summary, out / "tables" / "robustness_summary.csv"),
            "plants": _csv(plant_rows(result), out / "tables" / "robustness_plants.csv")}


def study_section(result: StudyResult, paths: dict[str, Path]) -> str:
    """The report's robustness section (figures and the summary table), in the style of
    :func:`stewart_dyn.studies.reproduce_report.design_section`."""
    rows = result.summary()
    table = [{"scenario": r["scenario"], "controller": r["controller"],
              "RMS median / q90 (mm)": f"{r['rms_mm_median']:.3f} / {r['rms_mm_q90']:.3f}",
              "peak median / q90 (mm)": f"{r['peak_mm_median']:.2f} / {r['peak_mm_q90']:.2f}",
              "input TV median / q90 (V)": f"{r['tv_V_median']:.1f} / {r['tv_V_q90']:.1f}",
              "failure rate": f"{100 * r['failure_rate']:.1f} %", "status not ok": r["not_ok"]} for r in rows]
    best = {s: min((r for r in rows if r["scenario"] == s), key=lambda r: r["rms_mm_q90"]) for s in result.scenarios}
    verdict = "; ".join(f"{SCENARIO_TITLES[s]}: lowest 90 % RMS quantile {r['controller']} "
                        f"({r['rms_mm_q90']:.3f} mm)" for s, r in best.items())
    notes = (f"{result.plants.n} experiment plants drawn from the tolerances of data/robustness.toml (per-leg "
             "flow gain, valve lap, null bias, hysteresis, friction and leakage; supply pressure, pump flow limit, payload "
             "mass and position) and the controller's nominal-model error (M_TL, C_TL per leg +-20 %). Evaluation "
             "protocol as in the tracking table (3 s hold, metrics over the motion); the disturbance scenario adds "
             "the payload step and the leg-force pulse of [disturbance], unknown to the controllers. Failure: status "
             f"not ok, RMS error above {result.failure_rms_mm:g} mm or peak above {result.failure_peak_mm:g} mm. "
             f"{verdict}." + (f" Rollout time {result.seconds:.0f} s over the {result.timed_units} timed units."
                              if result.timed_units else ""))
    for text in result.extra.values():
        notes += f" {text}"
    tables = [table]
    if "disturbance" in result.scenarios:
        window_rows = disturbance_rows(result)
        tables.append(window_rows)
        notes += " " + disturbance_note(result, window_rows)
    return section("Robustness: SMC vs SMCSPO over drawn plants (Monte Carlo)", None,
                   [paths["box"], paths["cdf"], paths["drivers"]], tables=tables, notes=notes)


def _median_q90(m: dict[str, np.ndarray], name: str, fmt: str) -> str:
    """``"median / q90"`` of a metric over the plants (``inf``: no recovery in the window)."""
    med, q90 = percentiles(m[name], (50.0, 90.0))
    return f"{med:{fmt}} / {q90:{fmt}}"


def _fraction(values: np.ndarray) -> str:
    """The median of a saturation fraction over the plants, ``-`` where a controller has none."""
    return "-" if np.all(np.isnan(values)) else f"{np.nanmedian(values):.3f}"


def disturbance_rows(result: StudyResult) -> list[dict]:
    """The disturbance windows' table: per controller and event, over the plants, the
    median / 90 % quantile of the peak deviation, its integral and the recovery time, the
    fraction of plants that do not recover within the window, the saturation activity."""
    rows = []
    for run in result.runs:
        m = result.metrics[(run, "disturbance")]
        for event in EVENTS:
            rec = m[f"{event}_recovery_s"]
            rows.append({"controller": run, "event": event,
                         "peak deviation median / q90 (mm)": _median_q90(m, f"{event}_peak_mm", ".3f"),
                         "IAE median / q90 (mm s)": _median_q90(m, f"{event}_iae_mm_s", ".4f"),
                         "recovery to 0.1 mm median / q90 (s)": _median_q90(m, f"{event}_recovery_s", ".2f"),
                         "not recovered": f"{100 * np.mean(np.isinf(rec)):.0f} %",
                         "observer / controller saturated (median)": " / ".join(
                             _fraction(m[f"{event}_{part}_saturated"]) for part in ("observer", "controller")),
                         "robustness condition violated": (
                             f"{100 * np.mean(m['robust_condition'] == 0.0):.0f} % of plants"
                             if not np.all(np.isnan(m["robust_condition"])) else "-")})
    return rows


def disturbance_note(result: StudyResult, rows: list[dict]) -> str:
    """What the disturbance windows show, from their numbers."""
    d = result.disturbance
    events = "; ".join(f"{event}: " + ", ".join(
        f"{r['controller']} {r['peak deviation median / q90 (mm)']} mm, recovered after "
        f"{r['recovery to 0.1 mm median / q90 (s)']} s" for r in rows if r["event"] == event) for event in EVENTS)
    what = " and ".join(event_label(e, d) for e in EVENTS) if d else "the payload step and the leg-force pulse"
    return ("Disturbance windows (second table): each disturbed plant is run beside the same plant without the "
            "disturbance (same noise), and the deviation between the two is judged from each event to the next "
            f"(or the motion's end): {what}. Peak deviation and recovery time (the time after which every "
            "leg's deviation stays within 0.1 mm; inf: not within the window), median / 90 % quantile over the "
            f"plants: {events}. The whole-run RMS of the first table averages these events over the motion.")


__all__ = ["PLANT_WINDOW_METRICS", "disturbance_note", "disturbance_rows", "plot_boxes", "plot_cdfs", "plot_drivers",
           "plant_rows", "study_section", "write_outputs"]
