"""Figure of an axis identification: fit and validation, position and force."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

from ..core.atomic import atomic_savefig
from .axis_sim import Validation

__all__ = ["axis_figure", "plot_axis"]


def _panels(ax_pos, ax_err, ax_force, v: Validation, label: str, force_unit: str) -> None:
    t = v.time - v.time[0]
    ax_err.plot(t, 1e3 * (v.simulated - v.position), color="C3", lw=0.8)
    ax_err.set_ylabel("simulated - measured (mm)")
    ax_err.set_title(f"{label}: position error", fontsize=9)
    ax_pos.plot(t, 1e3 * v.position, color="0.3", lw=1.0, label="measured")
    ax_pos.plot(t, 1e3 * v.simulated, color="C1", lw=1.0, ls="--", label="model (simulated)")
    ax_pos.set_title(f"{label}: position, RMS error {1e3 * v.position_rms:.3g} mm, "
                     f"fit {100 * v.position_fit:.1f} %", fontsize=9)
    ax_pos.set_ylabel("position (mm)")
    ax_pos.legend(fontsize=8, loc="best")
    ax_force.plot(t, v.force, color="0.3", lw=1.0, label="k u (recorded input, filtered)")
    ax_force.plot(t, v.force_model, color="C0", lw=0.8, alpha=0.8,
                  label="m x'' + c x' + f_c sign x' + f_0 (measured motion)")
    ax_force.set_title(f"{label}: force, relative error {100 * v.force_rel_error:.1f} %", fontsize=9)
    ax_force.set_ylabel(f"force ({force_unit})")
    ax_force.set_xlabel("time (s)")
    ax_force.legend(fontsize=8, loc="best")


def axis_figure(fit_run: Validation, validation: Validation | None, *, per_unit_gain: bool,
                title: str = "") -> plt.Figure:
    """Two columns (fit record, validation record) x three rows (position, its error, force)."""
    cols = 1 if validation is None else 2
    fig, axes = plt.subplots(3, cols, figsize=(6.5 * cols, 8.5), squeeze=False,
                             constrained_layout=True)
    unit = "input units (per unit gain)" if per_unit_gain else "N"
    _panels(axes[0, 0], axes[1, 0], axes[2, 0], fit_run, "fit record", unit)
    if validation is not None:
        _panels(axes[0, 1], axes[1, 1], axes[2, 1], validation, "validation record", unit)
        for row in range(3):                       # compared panels share their y range
            lo = min(a.get_ylim()[0] for a in axes[row])
            hi = max(a.get_ylim()[1] for a in axes[row])
            for a in axes[row]:
                a.set_ylim(lo, hi)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_axis(fit_run: Validation, validation: Validation | None, path: str | Path, *,
              per_unit_gain: bool, title: str = "") -> Path:
    """:func:`axis_figure` written to ``path`` (PNG), atomically."""
    fig = axis_figure(fit_run, validation, per_unit_gain=per_unit_gain, title=title)
    try:
        return atomic_savefig(fig, path, dpi=110)
    finally:
        plt.close(fig)
