"""The paper's figures from our runs: Fig. 6 (reference), Fig. 7-8 (simulation), Fig. 9-10
("experiment"). Every figure is written as PNG and SVG; functions return the PNG path.

Closed-loop figures show the motion, ``t >= 0``; the hold at home before it (the
evaluation protocol, :mod:`stewart_dyn.studies.evaluation`) is named in each title."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.pyplot as plt

from ..core.atomic import save_png_svg
from ..model.trajectory import LegReference
from .evaluation import PlantEvaluation, actual_perturbation, true_leg_velocity

LEG_COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"][:6]


def save(fig: plt.Figure, out: Path, name: str) -> Path:
    """Write ``name``.png and ``name``.svg under ``out`` (:func:`~stewart_dyn.core.atomic.save_png_svg`);
    close the figure."""
    png = save_png_svg(fig, out, name)
    plt.close(fig)
    return png


def _legs(ax, t, values, scale=1.0, ylabel="", title=""):
    for j in range(6):
        ax.plot(t, scale * values[:, j], color=LEG_COLORS[j], lw=1.0, label=f"leg {j + 1}")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def _protocol(res) -> str:
    """Title suffix naming the hold before the motion."""
    hold = res.reference.hold_duration
    return f" (after a {hold:g} s hold at home)" if hold > 0 else ""


def fig6_reference(ref: LegReference, out: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    m = ref.motion
    _legs(axes[0], ref.t[m], ref.position[0][m], 1e3, "leg length (mm)", "(a) reference trajectory for position")
    _legs(axes[1], ref.t[m], ref.velocity[0][m], 1e3, "leg rate (mm/s)", "(b) reference trajectory for velocity")
    axes[0].legend(fontsize=7, ncol=3)
    axes[1].set_xlabel("t (s)")
    return save(fig, out, "fig6_reference")


def fig7_simulation(ev: PlantEvaluation, out: Path, label: str = "SMCSPO") -> Path:
    res, g = ev.results[label], ev.gains[label]
    m = res.reference.motion
    t = res.t[m]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    ld = true_leg_velocity(res)[0]
    _legs(axes[0, 0], t, res.error[0][m], 1e3, "error (mm)", "(a) position tracking error")
    _legs(axes[0, 1], t, (ld - res.reference.velocity[0])[m], 1e3, "error (mm/s)",
          "(b) velocity tracking error")
    _legs(axes[1, 0], t, res.u[0][m], 1.0, "U_A (V)", "(c) input of the system")
    actual = actual_perturbation(res, g.alpha3)[m]
    _legs(axes[1, 1], t, res.diag["psi_hat"][0][m], 1.0, "m/s^2",
          "(d) perturbation estimate (dashed: the actual term of (e))")
    for j in range(6):
        axes[1, 1].plot(t, actual[:, j], color=LEG_COLORS[j], lw=0.8, ls="--", alpha=0.6)
    _legs(axes[2, 0], t, actual, 1.0, "m/s^2", "(e) actual nonlinear term")
    axes[2, 0].sharey(axes[1, 1])
    _legs(axes[2, 1], t, res.diag["s_hat"][0][m], 1.0, "m/s", "(f) sliding surface (estimated)")
    axes[0, 0].legend(fontsize=7, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Fig. 7: SMCSPO on the {ev.plant} plant, lambda_d = {g.lambda_d:g}{_protocol(res)}")
    return save(fig, out, f"fig7_{ev.plant}_smcspo")


def fig8_compensation(ev: PlantEvaluation, out: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, style in (("SMCSPO", "-"), ("SMCSPO beta=0", "--")):
        res = ev.results[label]
        m = res.reference.motion
        axes[0].plot(res.t[m], 1e3 * res.error[0, m, 0], style, label=f"{label} (leg 1)")
        axes[1].plot(res.t[m], res.u[0, m, 0], style, label=f"{label} (leg 1)")
    axes[0].set_ylabel("position error (mm)")
    axes[0].set_title("(a) comparison of position error", fontsize=10)
    axes[1].set_ylabel("U_A (V)")
    axes[1].set_title("(b) comparison of input", fontsize=10)
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 8: with (beta = 1) and without (beta = 0) perturbation compensation,\n"
                 f"{ev.plant} plant{_protocol(res)}", fontsize=10)
    return save(fig, out, f"fig8_{ev.plant}_compensation")


def common_limits(ev: PlantEvaluation, labels: list[str]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The y ranges (error in mm, input in V) that hold the motion of every run ``labels`` of
    ``ev``, with a 5 % margin: compared figures (Figs. 9, 10) share their axes."""
    def span(values: list) -> tuple[float, float]:
        lo, hi = min(float(v.min()) for v in values), max(float(v.max()) for v in values)
        pad = 0.05 * (hi - lo or 1.0)
        return lo - pad, hi + pad

    runs = [ev.results[k] for k in labels if k in ev.results]
    m = [r.reference.motion for r in runs]
    return (span([1e3 * r.error[0][mm] for r, mm in zip(runs, m)]), span([r.u[0][mm] for r, mm in zip(runs, m)]))


def fig_experiment(ev: PlantEvaluation, label: str, number: int, out: Path,
                   limits: tuple[tuple[float, float], tuple[float, float]] | None = None) -> Path:
    """Fig. 9 / 10: the position error and the input of run ``label``; ``limits`` (error mm,
    input V) from :func:`common_limits` so that compared figures share their axes."""
    res = ev.results[label]
    m = res.reference.motion
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _legs(axes[0], res.t[m], res.error[0][m], 1e3, "error (mm)", "(a) position tracking error")
    _legs(axes[1], res.t[m], res.u[0][m], 1.0, "U_A (V)", "(b) input of the system")
    if limits is not None:
        axes[0].set_ylim(*limits[0])
        axes[1].set_ylim(*limits[1])
    axes[0].legend(fontsize=7, ncol=3)
    axes[1].set_xlabel("t (s)")
    fig.suptitle(f"Fig. {number}: {label} on the {ev.plant} plant{_protocol(res)}", fontsize=10)
    plant = ev.plant.replace(", ", "_").replace(" ", "_")
    return save(fig, out, f"fig{number}_{plant}_{label.lower().replace(' ', '_').replace('=', '')}")


def metrics_table(evaluations: list[PlantEvaluation]) -> list[dict]:
    """Rows ``{plant, controller, metric...}`` of every run."""
    return [{"plant": ev.plant, "controller": label, **{k: round(v, 4) for k, v in m.items()}}
            for ev in evaluations for label, m in ev.metrics.items()]


def write_csv(rows: list[dict], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path

