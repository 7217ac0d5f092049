r"""A plain alternative for comparison: swept sine + Welch/CSD estimate + the same fit.

A linear chirp (:func:`scipy.signal.chirp`) from :math:`f_0` to :math:`f_1` drives the system
once (not periodic); the frequency response is the :math:`H_1` estimate
:math:`\hat H(f) = \hat S_{uy}(f) / \hat S_{uu}(f)` with :func:`scipy.signal.csd` and
:func:`scipy.signal.welch` (Hann window, 50 % overlap), its coherence from
:func:`scipy.signal.coherence`; the 2nd-order model is then fitted by
:func:`~.fit.fit_frequency_response` over the same band as the TSP method. Differences with
signal compression: leakage and the transient at the start bias :math:`\hat H`, the
window smooths the resonance, and there is no variance over periods: the variance of
:math:`\hat H` is the usual coherence-based estimate
:math:`\sigma_k^2 = (1 - \gamma_k^2)/(\gamma_k^2 n_d)\,|\hat H_k|^2` (:math:`n_d` segments,
overlap correlation ignored), which the fit uses as weights (``weighting="variance"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from ..core.exceptions import ConfigurationError
from .compression import data_error
from .experiment import Respond
from .fit import FitOptions, SecondOrderFit, fit_frequency_response
from .model import PhysicalParameters, physical_parameters

__all__ = ["SweptSineResult", "chirp_command", "identify_swept_sine"]


@dataclass(frozen=True)
class SweptSineResult:
    """Result of :func:`identify_swept_sine`.

    Attributes
    ----------
    frequencies_hz, frf, coherence : ndarray
        Welch frequency grid (Hz), :math:`H_1` estimate and coherence.
    fit : SecondOrderFit
        The 2nd-order fit.
    physical : PhysicalParameters or None
        :math:`M_{TL}, C_{TL}` when a loop gain was given.
    experiment_s : float
        Duration of the experiment (s).
    """

    frequencies_hz: np.ndarray
    frf: np.ndarray
    coherence: np.ndarray
    fit: SecondOrderFit
    physical: PhysicalParameters | None
    experiment_s: float


def chirp_command(fs: float, duration_s: float, amplitude: float, f0_hz: float = 0.2,
                  f1_hz: float = 10.0, ramp_rate: float = 0.0, sweep: str = "linear"
                  ) -> np.ndarray:
    r"""Chirp of amplitude :math:`A` (m) from :math:`f_0` to :math:`f_1` plus a ramp :math:`v t`.

    ``sweep`` is the :func:`scipy.signal.chirp` method: ``"linear"``
    (:math:`A\sin 2\pi(f_0 t + (f_1 - f_0) t^2 / 2T)`) or ``"logarithmic"``.
    """
    if not (duration_s > 0 and amplitude > 0 and 0 < f0_hz < f1_hz <= fs / 2):
        raise ConfigurationError("chirp needs duration > 0, amplitude > 0 and "
                                 "0 < f0 < f1 <= fs/2")
    t = np.arange(int(round(duration_s * fs))) / fs
    return amplitude * sps.chirp(t, f0_hz, t[-1], f1_hz, method=sweep, phi=-90.0) \
        + ramp_rate * t


def identify_swept_sine(respond: Respond, fs: float, duration_s: float, amplitude: float, *,
                        f0_hz: float = 0.2, f1_hz: float = 10.0, ramp_rate: float = 0.0,
                        sweep: str = "linear", segment_s: float = 2.56,
                        loop_gain: float | None = None,
                        options: FitOptions = FitOptions(weighting="variance")
                        ) -> SweptSineResult:
    """Run the swept-sine experiment on ``respond`` and fit the 2nd-order model.

    Parameters
    ----------
    respond : callable ``(u) -> y``
        As for :func:`~.experiment.identify`.
    fs, duration_s, amplitude : float
        Sample rate (Hz), chirp duration (s), chirp amplitude (m).
    f0_hz, f1_hz : float
        Sweep band (Hz).
    sweep : {"linear", "logarithmic"}
        Sweep law (:func:`chirp_command`).
    ramp_rate : float
        Superposed ramp (m/s) for one-direction motion (removed by linear detrending).
    segment_s : float
        Welch segment length (s); its inverse is the frequency resolution.
    loop_gain : float, optional
        :math:`K = K_p K_{SV}` (N/m) for :math:`M_{TL}, C_{TL}`.
    options : FitOptions
        Fit settings; ``weighting="variance"`` (default here) suits the non-flat Welch
        estimate.

    Returns
    -------
    SweptSineResult
    """
    u = chirp_command(fs, duration_s, amplitude, f0_hz, f1_hz, ramp_rate, sweep)
    y = np.asarray(respond(u.copy()), dtype=float)
    if y.shape != u.shape or not np.all(np.isfinite(y)):
        raise data_error(f"respond(u) returned shape {y.shape} (expected {u.shape}) or "
                         f"non-finite samples")
    nper = min(int(round(segment_s * fs)), u.size)
    kw = dict(fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend="linear")
    freqs, s_uy = sps.csd(u, y, **kw)
    _, s_uu = sps.welch(u, **kw)
    _, coh = sps.coherence(u, y, **kw)
    frf = s_uy / s_uu
    n_avg = 1 + (u.size - nper) // (nper - nper // 2)
    gamma2 = np.clip(coh, 1e-9, 1.0 - 1e-12)
    frf_var = (1.0 - gamma2) / (gamma2 * n_avg) * np.abs(frf) ** 2
    valid = (freqs >= f0_hz) & (freqs <= f1_hz) & (s_uu > 1e-6 * s_uu.max())
    fit = fit_frequency_response(freqs, frf, fs, frf_var=frf_var, coherence=coh, valid=valid,
                                 options=options)
    physical = None
    if loop_gain is not None:
        physical = physical_parameters(fit.omega_n, fit.zeta, loop_gain, fit.log_covariance[:2, :2])
    return SweptSineResult(freqs, frf, coh, fit, physical, u.size / fs)
