r"""Figures of the control analysis: Fig. 3 (SPO vs SO), Fig. 4 (SMC vs SMCSPO) and the
single-cylinder runs of Figs. 7-8.

All Bode magnitudes are plotted in dB over the normalized frequency
:math:`\omega/\lambda_d` (log axis), as in the paper.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..core.atomic import atomic_savefig
from .frequency import crossover_frequencies, frequency_responses

if TYPE_CHECKING:
    from .single_cylinder import SimulationResult


def _db(x: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(x))


def _bode_panels(lambda_d: float, panels: Sequence[tuple[str, Sequence[tuple[str, str, str]], str]],
                 cross: Sequence[float], title: str, path: str | Path | None,
                 w_range: tuple[float, float] = (1e-2, 1e2)) -> plt.Figure:
    """Magnitude panels: ``panels = [(ylabel, [(key, label, style), ...], crossover_key)]``."""
    wn = np.logspace(np.log10(w_range[0]), np.log10(w_range[1]), 600)
    resp = frequency_responses(lambda_d, wn * lambda_d)
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 3.2 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, (ylabel, curves, _), wc in zip(axes[:, 0], panels, cross):
        for key, label, style in curves:
            ax.semilogx(wn, _db(resp[key]), style, label=label)
        if np.isfinite(wc):
            ax.axvline(wc / lambda_d, color="0.5", lw=0.8, ls=":")
            ax.annotate(f"crossover {wc / lambda_d:.3f}", (wc / lambda_d, ax.get_ylim()[0]),
                        xytext=(4, 6), textcoords="offset points", fontsize=8, color="0.3")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel(r"normalized frequency $\omega/\lambda_d$")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    if path is not None:
        atomic_savefig(fig, path, dpi=120)
    return fig


def plot_fig3(lambda_d: float = 20.0, path: str | Path | None = None) -> plt.Figure:
    r"""Fig. 3: :math:`|\tilde x_1/\Psi|` and :math:`|\tilde x_2/\Psi|` of SPO and SO, and
    :math:`|\hat\Psi/\Psi|` of the SPO."""
    c = crossover_frequencies(lambda_d)
    panels = [
        (r"$|\tilde x_1/\Psi|$ (dB s$^2$)",
         [("spo_x1_error", "SPO", "b-"), ("so_x1_error", "SO", "r--")], "spo_vs_so_x1"),
        (r"$|\tilde x_2/\Psi|$ (dB s)",
         [("spo_x2_error", "SPO", "b-"), ("so_x2_error", "SO", "r--")], "spo_vs_so_x2"),
        (r"$|\hat\Psi/\Psi|$ (dB)", [("spo_psi_hat", "SPO", "b-")], ""),
    ]
    cross = [c[p[2]] if p[2] else np.nan for p in panels]
    return _bode_panels(lambda_d, panels, cross,
                        rf"Fig. 3: SPO vs SO estimation errors, $\lambda_d$ = {lambda_d:g} rad/s",
                        path)


def plot_fig4(lambda_d: float = 20.0, path: str | Path | None = None) -> plt.Figure:
    r"""Fig. 4: :math:`|s/\Psi|` of SMC and SMCSPO (:math:`\beta = 1`, and :math:`\beta = 0`)."""
    c = crossover_frequencies(lambda_d)
    panels = [(r"$|s/\Psi|$ (dB s)",
               [("smc_s", "SMC", "r--"), ("smcspo_s", r"SMCSPO $\beta=1$", "b-"),
                ("smcspo_s_beta0", r"SMCSPO $\beta=0$", "g:")], "smcspo_vs_smc_s")]
    return _bode_panels(lambda_d, panels, [c["smcspo_vs_smc_s"]],
                        rf"Fig. 4: SMC vs SMCSPO, $\lambda_d$ = {lambda_d:g} rad/s "
                        rf"(max gap {c['smcspo_vs_smc_max_gap_db']:.1f} dB)", path)


def plot_runs(runs: Mapping[str, SimulationResult], leg: int = 0,
              path: str | Path | None = None) -> plt.Figure:
    """Figs. 7-8 analogue: tracking error, valve command, perturbation estimate against the
    actual perturbation, and sliding variable, one line per run (``{label: result}``)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    for label, res in runs.items():
        line, = axes[0].plot(res.t, 1e3 * res.error[:, leg], label=label)
        axes[1].plot(res.t, res.u[:, leg], label=label)
        if "psi_hat" in res.diag:
            axes[2].plot(res.t, res.diag["psi_hat"][:, leg], color=line.get_color(),
                         label=f"{label}: estimate")
            axes[2].plot(res.t, res.psi_actual[:, leg], ":", color=line.get_color(), lw=1.0,
                         label=f"{label}: actual")
        axes[3].plot(res.t, res.diag["s_hat"][:, leg], label=label)
    for ax, yl in zip(axes, ["error (mm)", r"$U_A$ (V)", r"$\Psi$ (m/s$^2$)", r"$\hat s$ (m/s)"]):
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("single cylinder (Eq. 26) with gravity, Coulomb friction, sinusoidal load")
    fig.tight_layout()
    if path is not None:
        atomic_savefig(fig, path, dpi=110)
    return fig
