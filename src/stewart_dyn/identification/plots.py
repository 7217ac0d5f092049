"""Figures of signal-compression identification (matplotlib).

:func:`test_signal_figure` and :func:`result_figure` return the figure (for a notebook);
:func:`plot_test_signal` and :func:`plot_result` write it as PNG and close it. The
backend is left to the caller (the scripts and the CLI choose Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..core.atomic import atomic_savefig
from .experiment import IdentificationResult
from .model import impulse_response
from .signal import ExperimentDesign, tsp_spectrum

__all__ = ["test_signal_figure", "result_figure", "plot_test_signal", "plot_result"]


def test_signal_figure(design: ExperimentDesign) -> plt.Figure:
    """One TSP period, its magnitude and group delay, and the full command with its ramp."""
    x = design.pulse()
    t = np.arange(design.n_period) / design.fs
    spec = tsp_spectrum(design.n_period, design.stretch, design.n_band)
    freqs = np.fft.rfftfreq(design.n_period, 1.0 / design.fs)
    band = np.flatnonzero(np.abs(spec) > 0)
    pairs = band[np.isin(band + 1, band)]
    step = np.angle(spec[pairs + 1] * np.conj(spec[pairs]))  # -2 pi tau / N per bin
    delay = np.mod(-step * design.n_period / (2 * np.pi), design.n_period) / design.fs
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5))
    ax[0, 0].plot(t, 1e3 * x, lw=0.8)
    ax[0, 0].set(title="(a) one TSP period", xlabel="t (s)", ylabel="command (mm)")
    ax[0, 1].plot(freqs, np.abs(spec), ".-", ms=3)
    ax[0, 1].set(title="(b) magnitude (flat in band)", xlabel="f (Hz)", ylabel="|X_k| (norm.)",
                 ylim=(-0.05, 1.15))
    ax[1, 0].plot(freqs[pairs] + 0.5 * design.resolution_hz, delay, ".", ms=3)
    ax[1, 0].set(title="(c) group delay (mod period): linear sweep", xlabel="f (Hz)",
                 ylabel="group delay (s)", ylim=(0, design.period_s))
    cmd = design.command()
    ax[1, 1].plot(design.time(), 1e3 * cmd, lw=0.6)
    for p in range(1, design.n_settle + design.n_periods):
        ax[1, 1].axvline(p * design.period_s, color="0.8", lw=0.6)
    ax[1, 1].axvspan(0, design.n_settle * design.period_s, color="0.9", label="settling")
    ax[1, 1].set(title=f"(d) command, ramp {1e3 * design.ramp_rate:g} mm/s", xlabel="t (s)",
                 ylabel="command (mm)")
    ax[1, 1].legend(loc="upper left")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"Time-stretched pulse: N = {design.n_period} at {design.fs:g} Hz, "
                 f"stretch {design.stretch:g}, band 0-{design.n_band * design.resolution_hz:.3g}"
                 f" Hz, peak {1e3 * design.amplitude:g} mm")
    fig.tight_layout()
    return fig


def plot_test_signal(design: ExperimentDesign, path: str | Path) -> Path:
    """:func:`test_signal_figure` written to ``path`` (PNG); the figure is closed."""
    path = Path(path)
    fig = test_signal_figure(design)
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def result_figure(result: IdentificationResult, title: str = "") -> plt.Figure:
    """Six panels: command and response (trend removed), compressed impulse response vs
    model, and magnitude, phase and coherence of the frequency response."""
    r, c, f = result, result.compressed, result.fit
    t = np.arange(r.command.size) / r.fs
    fig, ax = plt.subplots(2, 3, figsize=(15, 7.5))
    settle = r.n_settle * r.n_period / r.fs
    for a, sig, trend, name in ((ax[0, 0], r.command, c.command_trend, "command"),
                                (ax[0, 1], r.response, c.response_trend, "position")):
        detrended = sig - trend * t
        a.plot(t, 1e3 * (detrended - detrended[r.n_settle * r.n_period:].mean()), lw=0.5)
        a.axvspan(0, settle, color="0.9")
        label = f"{name} - {1e3 * trend:.3g} mm/s * t" if abs(trend) > 1e-6 else name
        a.set(xlabel="t (s)", ylabel=f"{label} (mm)")
    ax[0, 0].set_title("(a) test signal, ramp removed (grey: settling)")
    moved = ("direction not checked" if r.direction is None
             else f"moving in {r.direction}: {100 * r.direction_fraction:.1f} % of samples")
    ax[0, 1].set_title(f"(b) measured response, trend removed\n{moved}")
    n_show = int(min(c.n_period, np.ceil(10.0 / (f.zeta * f.omega_n) * r.fs)))
    tn = np.arange(n_show) / r.fs
    model = impulse_response(f.omega_n, f.zeta, f.gain, c.n_period, r.fs, f.options.loop,
                             f.options.delay, c.excited)[:n_show]
    ax[0, 2].fill_between(tn, c.impulse[:n_show] - 2 * c.impulse_std[:n_show],
                          c.impulse[:n_show] + 2 * c.impulse_std[:n_show], color="C0",
                          alpha=0.25, lw=0, label="+-2 std of the mean")
    ax[0, 2].plot(tn, c.impulse[:n_show], ".", ms=4, color="C0",
                  label=f"compressed (mean of {c.n_used} periods)")
    ax[0, 2].plot(tn, model, "-", color="C3", lw=1.2, label="fitted 2nd-order model")
    ax[0, 2].set(title="(c) equivalent impulse response", xlabel="t (s)",
                 ylabel="h (m/m per sample)")
    ax[0, 2].legend(fontsize=8)
    ex = c.excited
    fx = c.frequencies_hz[ex]
    fine = np.linspace(fx.min(), fx.max(), 400)
    model_frf = f.frf(fine, r.fs)
    sigma = np.sqrt(c.frf_var[ex])
    ax[1, 0].errorbar(fx, np.abs(c.frf[ex]), yerr=2 * sigma, fmt=".", ms=4, lw=0.6,
                      label="compressed +-2 std")
    ax[1, 0].plot(fine, np.abs(model_frf), color="C3", lw=1.2, label="model")
    ax[1, 0].set(title="(d) magnitude", xlabel="f (Hz)", ylabel="|H| (m/m)", xscale="log",
                 yscale="log")
    ax[1, 1].errorbar(fx, np.degrees(np.unwrap(np.angle(c.frf[ex]))),
                      yerr=np.degrees(2 * sigma / np.abs(c.frf[ex])), fmt=".", ms=4, lw=0.6,
                      label="compressed +-2 std")
    ax[1, 1].plot(fine, np.degrees(np.unwrap(np.angle(model_frf))), color="C3", lw=1.2,
                  label="model")
    ax[1, 1].set(title="(e) phase", xlabel="f (Hz)", ylabel="phase (deg)", xscale="log")
    ax[1, 2].plot(fx, c.coherence[ex], ".-", ms=4, lw=0.6)
    ax[1, 2].set(title=f"(f) coherence over periods (mean in band {f.mean_coherence:.3f})",
                 xlabel="f (Hz)", ylabel="coherence", ylim=(0, 1.05), xscale="log")
    for a in ax[1]:
        a.axvspan(*f.band_hz, color="C2", alpha=0.08, label="fit band")
    ax[1, 0].legend(fontsize=8)
    for a in ax.flat:
        a.grid(alpha=0.3)
    summary = (f"omega_n = {f.omega_n:.3f} rad/s, zeta = {f.zeta:.4f}, g = {f.gain:.4f}")
    if r.physical is not None:
        summary += (f"; M_TL = {r.physical.m_tl:.1f} kg, "
                    f"C_TL = {r.physical.c_tl:.0f} N s/m")
    summary += (f"; rel. residual {f.rel_residual:.3g}, normalized {f.normalized_residual:.3g}")
    summary += "  [ok]" if r.ok else f"  [FLAGGED: {', '.join(r.flags)}]"
    fig.suptitle(f"{title}\n{summary}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_result(result: IdentificationResult, path: str | Path, title: str = "") -> Path:
    """:func:`result_figure` written to ``path`` (PNG); the figure is closed."""
    path = Path(path)
    fig = result_figure(result, title)
    atomic_savefig(fig, path, dpi=80)
    plt.close(fig)
    return path
