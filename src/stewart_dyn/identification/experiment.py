r"""Entry points: one signal-compression identification experiment on any SISO system.

:func:`identify` sends the TSP command of an :class:`~.signal.ExperimentDesign` to a callable
``respond(u) -> y`` (a simulated plant, a test system, a driver of a real platform) and
returns an :class:`IdentificationResult`; :func:`analyze` does the same on arrays that were
recorded elsewhere (see :mod:`.recorded` for the CSV format). Both: compression
(:mod:`.compression`), 2nd-order fit (:mod:`.fit`), conversion with the loop gain
:math:`K = K_p K_{SV}` to :math:`M_{TL} = K/\omega_n^2`, :math:`C_{TL} = 2\zeta\omega_n M_{TL}`
(Eq. 25, Table 1), and a check that the rod moved in the intended direction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.options import Direction
from ..core.exceptions import ConfigurationError
from ..hydraulics.direction import DEFAULT_HYSTERESIS, EXPANSION, RETRACTION, motion_direction
from ..model.nominal import DIRECTIONS
from .closed_loop import ClosedLoopModel, paper_definition
from .compression import CompressedResponse, compress, data_error
from .fit import FitOptions, SecondOrderFit, fit_second_order
from .verdict import unsupported_reason
from .model import PhysicalParameters, physical_parameters
from .signal import ExperimentDesign

__all__ = ["Respond", "IdentificationResult", "identify", "analyze", "direction_fraction"]

#: Fields of each closed-loop reading stored as ``<reading>_<field>`` (e.g. ``analog_fit_m_tl``).
PAPER_FIELDS = ("omega_n", "zeta", "m_tl", "c_tl")

#: One experiment: sampled command ``u`` (m) -> sampled measured position ``y`` (m), same length.
Respond = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class IdentificationResult:
    r"""Everything one experiment produced.

    Attributes
    ----------
    command, response : ndarray, shape (n,)
        The command sent (m) and the position measured (m).
    fs : float
        Sample rate (Hz).
    n_period, n_settle : int
        Period (samples) and settling periods of the experiment.
    compressed : CompressedResponse
        Equivalent impulse/frequency response with its spread over periods.
    fit : SecondOrderFit
        :math:`\omega_n, \zeta, g` with standard errors and quality measures.
    physical : PhysicalParameters or None
        :math:`M_{TL}, C_{TL}` (None when no loop gain was given).
    direction : str or None
        ``"expansion"``, ``"retraction"`` or None (not checked).
    direction_fraction : float
        Fraction of the analysed samples whose smoothed velocity has the intended sign.
    flags : tuple of str
        The fit's flags plus ``"direction_violated"``; empty for a trustworthy result.
    elapsed_s : float
        Wall-clock time of the experiment and its analysis (s).
    """

    command: np.ndarray
    response: np.ndarray
    fs: float
    n_period: int
    n_settle: int
    compressed: CompressedResponse
    fit: SecondOrderFit
    physical: PhysicalParameters | None
    direction: Direction | None
    direction_fraction: float
    flags: tuple[str, ...]
    elapsed_s: float

    @property
    def ok(self) -> bool:
        """True when no flag is raised."""
        return not self.flags

    @property
    def not_identified(self) -> str | None:
        """Why the fit's values cannot be used (:func:`~.verdict.unsupported_reason`), or None."""
        return unsupported_reason(self.flags)

    @property
    def experiment_s(self) -> float:
        """Duration of the experiment on the system (s)."""
        return self.command.size / self.fs

    def summary(self) -> str:
        """One line: the identified parameters and the verdict."""
        f = self.fit
        text = (f"omega_n={f.omega_n:.3f}+-{f.omega_n_std:.3f} rad/s  "
                f"zeta={f.zeta:.4f}+-{f.zeta_std:.4f}  g={f.gain:.4f}")
        if self.physical is not None:
            p = self.physical
            text += (f"  M_TL={p.m_tl:.2f}+-{p.m_tl_std:.2f} kg  "
                     f"C_TL={p.c_tl:.1f}+-{p.c_tl_std:.1f} N s/m")
        verdict = "ok" if self.ok else "FLAGGED: " + ", ".join(self.flags)
        if self.not_identified:
            return f"not identified ({self.not_identified}; flags: {', '.join(self.flags)})"
        return f"{text}  rel.res={f.rel_residual:.3g}  coh={f.mean_coherence:.3f}  ({verdict})"

    def paper_definition(self) -> dict[str, ClosedLoopModel]:
        r"""Table 1 in the paper's (closed-loop, analog) definition:
        :func:`~.closed_loop.paper_definition` of this fit (empty without a loop gain)."""
        if self.physical is None:
            return {}
        return paper_definition(self.fit, self.compressed, self.physical.loop_gain, self.fs)

    def to_record(self) -> dict:
        """TOML-ready per-direction entry of ``identification.toml`` (SI units); a fit
        that cannot support its values (:attr:`not_identified`) keeps only ``ok``,
        ``flags``, ``identified = false`` and the ``reason``."""
        f, p = self.fit, self.physical
        if self.not_identified:
            return {"ok": False, "flags": list(self.flags), "identified": False,
                    "reason": self.not_identified}
        rec = {"omega_n": f.omega_n, "zeta": f.zeta, "static_gain": f.gain,
               "omega_n_std": f.omega_n_std, "zeta_std": f.zeta_std,
               "rel_residual": f.rel_residual, "normalized_residual": f.normalized_residual,
               "mean_coherence": f.mean_coherence, "direction_fraction": self.direction_fraction,
               "band_hz": list(f.band_hz), "ok": self.ok, "flags": list(self.flags)}
        if p is not None:
            rec.update(m_tl=p.m_tl, c_tl=p.c_tl, m_tl_std=p.m_tl_std, c_tl_std=p.c_tl_std,
                       loop_gain=p.loop_gain)
            for key, model in self.paper_definition().items():
                rec.update({f"{key}_{name}": getattr(model, name) for name in PAPER_FIELDS})
                if key == "analog_fit":
                    rec["analog_fit_rel_residual"] = model.rel_residual
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v)
                for k, v in rec.items()}


def direction_fraction(response: np.ndarray, fs: float, direction: Direction,
                       window_s: float = 0.05, hysteresis: float = DEFAULT_HYSTERESIS) -> float:
    r"""Fraction of samples in which the rod is in ``direction`` by the project's one
    criterion (:func:`~stewart_dyn.hydraulics.direction.motion_direction`, the direction of
    motion with hysteresis ``hysteresis`` in m/s), starting in ``direction``.

    The velocity is the difference quotient over ``window_s`` (s),
    :math:`(y_{n+w} - y_n)/(wT)`, which keeps the sensor noise from faking reversals.
    """
    w = max(1, int(round(window_s * fs)))
    velocity = (response[w:] - response[:-w]) * fs / w
    if not velocity.size:
        return np.nan
    intended = EXPANSION if direction == DIRECTIONS[0] else RETRACTION
    sigma, inside = intended, 0
    for v in velocity:
        sigma = motion_direction(sigma, v, hysteresis)
        inside += sigma == intended
    return inside / velocity.size


def analyze(command: np.ndarray, response: np.ndarray, fs: float, n_period: int,
            n_settle: int, *, loop_gain: float | None = None, direction: Direction | None = None,
            options: FitOptions = FitOptions(), min_direction_fraction: float = 0.99,
            elapsed_s: float = 0.0) -> IdentificationResult:
    r"""Identify from a recorded periodic experiment (arrays of the same length).

    Parameters
    ----------
    command : ndarray, shape (n,)
        Command applied (m), periodic with ``n_period`` up to a linear trend.
    response : ndarray, shape (n,)
        Measured position (m).
    fs : float
        Sample rate (Hz).
    n_period, n_settle : int
        Period (samples) and leading periods to discard.
    loop_gain : float, optional
        :math:`K = K_p K_{SV}` (N/m) of this direction; enables :math:`M_{TL}, C_{TL}`.
    direction : {"expansion", "retraction"}, optional
        Intended motion direction; checked on the analysed periods.
    options : FitOptions
        Fit settings.
    min_direction_fraction : float
        Flag ``"direction_violated"`` below this fraction.
    elapsed_s : float
        Time already spent (added to ``elapsed_s`` of the result).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    IdentificationError
        Unusable data (see :func:`~.compression.compress`).
    """
    t0 = time.perf_counter()
    if direction is not None and direction not in DIRECTIONS:
        raise ConfigurationError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    compressed = compress(command, response, n_period, n_settle, fs)
    fit = fit_second_order(compressed, options)
    physical = None
    if loop_gain is not None:
        cov = fit.log_covariance if np.all(np.isfinite(fit.log_covariance)) else None
        physical = physical_parameters(fit.omega_n, fit.zeta, loop_gain, cov, static_gain=fit.gain)
    flags = list(fit.flags)
    fraction = np.nan
    if direction is not None:
        used = np.asarray(response, dtype=float)[n_settle * n_period:]
        fraction = direction_fraction(used, fs, direction)
        if not fraction >= min_direction_fraction:
            flags.append("direction_violated")
    return IdentificationResult(
        command=np.asarray(command, dtype=float), response=np.asarray(response, dtype=float),
        fs=float(fs), n_period=int(n_period), n_settle=int(n_settle), compressed=compressed,
        fit=fit, physical=physical, direction=direction, direction_fraction=fraction,
        flags=tuple(flags), elapsed_s=elapsed_s + time.perf_counter() - t0)


def identify(respond: Respond, design: ExperimentDesign, *, loop_gain: float | None = None,
             direction: Direction | None = None, options: FitOptions = FitOptions(),
             resolution_hz: float | None = None,
             min_direction_fraction: float = 0.99) -> IdentificationResult:
    r"""Run one signal-compression experiment on ``respond`` and identify the loop.

    Parameters
    ----------
    respond : callable ``(u: ndarray) -> y: ndarray``
        One experiment on any system: ``u`` the sampled command (m) at ``design.fs``,
        ``y`` the sampled measured position (m), same length, ``y[n]`` measured at
        :math:`nT` (before ``u[n]`` takes effect). Positions are relative to any fixed
        operating point (the DC bin is not used).
    design : ExperimentDesign
        TSP, periods, offset and ramp.
    loop_gain : float, optional
        :math:`K = K_p K_{SV}` (N/m) of the direction driven; enables :math:`M_{TL}, C_{TL}`.
    direction : {"expansion", "retraction"}, optional
        Intended direction; defaults to the sign of ``design.ramp_rate`` (None: no ramp).
    options : FitOptions
        Fit settings.
    resolution_hz : float, optional
        Required frequency resolution; a coarser design raises before the experiment.
    min_direction_fraction : float
        See :func:`analyze`.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ConfigurationError
        The design is too short for ``resolution_hz``.
    IdentificationError
        ``respond`` returned the wrong length or non-finite samples.
    """
    if resolution_hz is not None:
        design.require_resolution(resolution_hz)
    u = design.command()
    t0 = time.perf_counter()
    y = np.asarray(respond(u.copy()), dtype=float)
    if y.shape != u.shape:
        raise data_error(f"respond(u) returned shape {y.shape} for a command of shape "
                         f"{u.shape}: one position sample per command sample is required")
    return analyze(u, y, design.fs, design.n_period, design.n_settle, loop_gain=loop_gain,
                   direction=direction if direction is not None else design.direction,
                   options=options, min_direction_fraction=min_direction_fraction,
                   elapsed_s=time.perf_counter() - t0)
