r"""The test signal of signal-compression identification: the time-stretched pulse (TSP).

The TSP (Aoshima 1981, Suzuki et al. 1995) is built in the frequency domain on the
:math:`N`-point DFT grid :math:`\omega_k = 2\pi k/N` (rad/sample), with a flat magnitude
and a quadratic phase

.. math::

    X_k = \exp\!\left(-j\,\frac{4\pi m k^2}{N^2}\right), \qquad k = 1, \dots, N/2,
    \qquad X_0 = 0, \qquad X_{N-k} = X_k^*,

so that its group delay :math:`\tau_k = 4 m k / N` samples grows linearly from 0 to
:math:`2m` at the Nyquist bin: the pulse is "stretched" into a linear chirp of
:math:`2m = s N` samples (``stretch`` :math:`s`). Its inverse filter is simply
:math:`X_k^* / |X_k|^2` (the time-reversed TSP), which "compresses" the response back into
the equivalent impulse response (:mod:`.compression`).

A band-limited variant keeps the flat magnitude and the linear sweep on bins
:math:`1..k_{max}` only (zero above): at 100 Hz sampling a cylinder loop with
:math:`\omega_n \approx 15` rad/s has little to tell above ~10 Hz, where a full-band TSP
would spend 80 % of its energy; for the same peak amplitude (hence the same rod velocity)
the band-limited pulse has :math:`\sqrt{N/2k_{max}}` times the in-band magnitude.

The DC bin is zero so the pulse has zero mean: the operating point, a gravity sag of the
P loop or a slow ramp only move the DC bin, which identification never uses.

The experiment (:class:`ExperimentDesign`) repeats the TSP periodically; the first
``n_settle`` periods let the transient die out (periodic steady state, so the DFT of one
period is exactly :math:`H(e^{j\omega_k}) X_k`), the following ``n_periods`` are
averaged. An offset and a slow ramp can be superposed so that a cylinder moves in one
direction only (expansion: ramp > 0, retraction: ramp < 0), as Table 1 of the paper
identifies each direction separately (Sec. 4.1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import validate
from ..core.exceptions import ConfigurationError
from ..model.nominal import DIRECTIONS
from ..core.options import Direction

__all__ = ["tsp_spectrum", "time_stretched_pulse", "ExperimentDesign"]


def _check_length_and_stretch(n: int, stretch: float, n_band: int | None = None) -> int:
    """Validate length, stretch and band; return the highest excited bin :math:`k_{max}`."""
    if not isinstance(n, (int, np.integer)) or n < 16 or n % 2:
        raise ConfigurationError(f"TSP length n must be an even integer >= 16, got {n!r}")
    if not (0.0 < stretch <= 1.0):
        raise ConfigurationError(
            f"TSP stretch (sweep duration as a fraction of the period) must lie in (0, 1], "
            f"got {stretch!r}")
    k_max = n // 2 if n_band is None else n_band
    if not isinstance(k_max, (int, np.integer)) or not (8 <= k_max <= n // 2):
        raise ConfigurationError(
            f"TSP band must cover 8 <= k_max <= n/2 = {n // 2} bins, got {k_max!r}")
    return int(k_max)


def tsp_spectrum(n: int, stretch: float, n_band: int | None = None) -> np.ndarray:
    r"""Unit-magnitude one-sided spectrum of the (band-limited) TSP.

    Parameters
    ----------
    n : int
        Period length :math:`N` in samples (even, >= 16).
    stretch : float
        Sweep duration as a fraction of the period, :math:`s \in (0, 1]`.
    n_band : int, optional
        Highest excited bin :math:`k_{max}` (default :math:`N/2`, the classic full-band
        TSP). Bins above it are zero: the sweep then spends all its time in the band of
        interest, which raises the in-band energy for a given peak amplitude.

    Returns
    -------
    ndarray, shape (n // 2 + 1,), complex
        :math:`X_k = e^{-j\pi s k^2/k_{max}}` for :math:`1 \le k \le k_{max}` (group delay
        :math:`sNk/k_{max}` samples: the sweep lasts :math:`sN` samples), 0 elsewhere. For
        :math:`k_{max} = N/2` this is :math:`e^{-j4\pi m k^2/N^2}` of the module docstring
        with :math:`m = sN/2` rounded to an integer so that the Nyquist bin is real. A
        circular shift of :math:`\lfloor N(1-s)/2 \rfloor` samples centres the sweep.
    """
    k_max = _check_length_and_stretch(n, stretch, n_band)
    k = np.arange(n // 2 + 1, dtype=float)
    sweep = stretch * n
    if k_max == n // 2:  # make the Nyquist bin real: phase pi * (m + shift) with integer m
        sweep = 2.0 * max(1, round(sweep / 2.0))
    shift = int((n - sweep) // 2)
    spec = np.exp(-1j * (np.pi * sweep * k**2 / (n * k_max) + 2.0 * np.pi * k * shift / n))
    spec[0] = 0.0
    spec[k_max + 1:] = 0.0
    if k_max == n // 2:
        spec[-1] = spec[-1].real
    return spec


def time_stretched_pulse(n: int, stretch: float, amplitude: float,
                         n_band: int | None = None) -> np.ndarray:
    r"""One period of the TSP in the time domain.

    Parameters
    ----------
    n : int
        Period length :math:`N` (samples).
    stretch : float
        Sweep fraction :math:`s` of the period (see :func:`tsp_spectrum`).
    amplitude : float
        Peak value :math:`\max_n |x_n|` of the pulse, in the unit of the command (m for a
        position reference).
    n_band : int, optional
        Highest excited bin (see :func:`tsp_spectrum`).

    Returns
    -------
    ndarray, shape (n,)
        Zero-mean chirp sweeping linearly from DC to bin :math:`k_{max}` over :math:`sN`
        samples.
    """
    if not (np.isfinite(amplitude) and amplitude > 0.0):
        raise ConfigurationError(f"TSP amplitude must be finite and > 0, got {amplitude!r}")
    x = np.fft.irfft(tsp_spectrum(n, stretch, n_band), n)
    return x * (amplitude / np.max(np.abs(x)))


@dataclass(frozen=True)
class ExperimentDesign:
    r"""A periodic TSP experiment: what :func:`~.experiment.identify` sends to the system.

    The defaults suit the paper's cylinder loops (:math:`\omega_n` = 13-16 rad/s, 100 Hz,
    0.02 mm sensor noise): a 2.56 s period (0.39 Hz resolution), the sweep filling the
    period (a periodic TSP needs no silence; :math:`s = 1` doubles the energy of
    :math:`s = 1/2`), band 0-10 Hz, 1 mm peak, 1 + 6 periods (17.9 s). With a ramp of
    15 mm/s (:meth:`for_direction`) a rod travels 0.27 m and never reverses.

    The command is

    .. math::

        u_n = u_0 + v\,n\,T + x_{n \bmod N}, \qquad n = 0, \dots, (P_s + P) N - 1,

    with :math:`T = 1/f_s`, offset :math:`u_0`, ramp rate :math:`v`, TSP :math:`x`,
    :math:`P_s` settling periods and :math:`P` averaged periods.

    Attributes
    ----------
    fs : float
        Sample rate :math:`f_s` (Hz); the paper's loop runs at 100 Hz (Sec. 4.2).
    n_period : int
        TSP period :math:`N` (samples); the frequency resolution is :math:`f_s/N` (Hz).
    stretch : float
        Sweep fraction :math:`s` of the period.
    amplitude : float
        TSP peak (m).
    n_periods : int
        Averaged periods :math:`P` (>= 2, so that the variance over periods exists).
    n_settle : int
        Leading periods discarded while the transient settles (>= 1).
    offset : float
        Constant :math:`u_0` added to the command (m).
    ramp_rate : float
        Ramp :math:`v` (m/s): > 0 keeps a cylinder expanding, < 0 retracting. The rod
        velocity due to the TSP is roughly :math:`\omega_n` times the amplitude (about
        10-15 mm/s per mm for Table 1), so :math:`|v|` must exceed it.
    f_max_hz : float or None
        Upper edge of the excited band (Hz); None: the full band up to :math:`f_s/2`.
    """

    fs: float = 100.0
    n_period: int = 256
    stretch: float = 1.0
    amplitude: float = 1.0e-3
    n_periods: int = 6
    n_settle: int = 1
    offset: float = 0.0
    ramp_rate: float = 0.0
    f_max_hz: float | None = 10.0

    def __post_init__(self) -> None:
        validate.positive(self.fs, "ExperimentDesign.fs (sample rate)", "Hz", error=ConfigurationError)
        if self.f_max_hz is not None:
            validate.positive(self.f_max_hz, "ExperimentDesign.f_max_hz", "Hz", error=ConfigurationError)
        validate.number(self.stretch, "ExperimentDesign.stretch", unit="-", low=0.0, high=1.0, closed_low=False,
                        error=ConfigurationError)
        _check_length_and_stretch(self.n_period, self.stretch, self.n_band)
        validate.positive(self.amplitude, "ExperimentDesign.amplitude (TSP peak)", "m", error=ConfigurationError)
        if not isinstance(self.n_periods, (int, np.integer)) or self.n_periods < 2:
            raise ConfigurationError(
                f"n_periods (averaged periods) must be an integer >= 2 so that the variance "
                f"over periods exists, got {self.n_periods!r}")
        if not isinstance(self.n_settle, (int, np.integer)) or self.n_settle < 1:
            raise ConfigurationError(
                f"n_settle must be an integer >= 1 (the first period is a transient), "
                f"got {self.n_settle!r}")
        validate.number(self.offset, "ExperimentDesign.offset", unit="m", error=ConfigurationError)
        validate.number(self.ramp_rate, "ExperimentDesign.ramp_rate", unit="m/s", error=ConfigurationError)

    @property
    def period_s(self) -> float:
        """Duration of one TSP period, :math:`N/f_s` (s)."""
        return self.n_period / self.fs

    @property
    def resolution_hz(self) -> float:
        """Frequency resolution :math:`f_s/N` (Hz)."""
        return self.fs / self.n_period

    @property
    def n_band(self) -> int:
        r"""Highest excited bin :math:`k_{max} = \min(\lfloor f_{max} N / f_s \rfloor, N/2)`."""
        if self.f_max_hz is None:
            return self.n_period // 2
        return min(int(self.f_max_hz * self.n_period / self.fs), self.n_period // 2)

    @property
    def n_samples(self) -> int:
        """Total number of command samples :math:`(P_s + P) N`."""
        return (self.n_settle + self.n_periods) * self.n_period

    @property
    def duration_s(self) -> float:
        """Total experiment duration (s), settling periods included."""
        return self.n_samples / self.fs

    @property
    def travel_m(self) -> float:
        """Stroke the ramp uses, :math:`|v|` times the duration (m), plus the TSP peak-to-peak."""
        return abs(self.ramp_rate) * self.duration_s + 2.0 * self.amplitude

    @property
    def direction(self) -> Direction | None:
        """``"expansion"`` for a positive ramp, ``"retraction"`` for a negative one."""
        if self.ramp_rate == 0.0:
            return None
        return DIRECTIONS[0] if self.ramp_rate > 0.0 else DIRECTIONS[1]

    def pulse(self) -> np.ndarray:
        """One TSP period, shape ``(n_period,)`` (m)."""
        return time_stretched_pulse(self.n_period, self.stretch, self.amplitude, self.n_band)

    def time(self) -> np.ndarray:
        """Sample instants :math:`nT` of the command (s), shape ``(n_samples,)``."""
        return np.arange(self.n_samples) / self.fs

    def command(self) -> np.ndarray:
        """The full command :math:`u_n` (m), shape ``(n_samples,)``."""
        periodic = np.tile(self.pulse(), self.n_settle + self.n_periods)
        return self.offset + self.ramp_rate * self.time() + periodic

    def for_direction(self, direction: Direction, ramp_speed: float) -> "ExperimentDesign":
        """A copy whose ramp of speed ``ramp_speed`` (m/s, > 0) drives ``direction``."""
        if direction not in DIRECTIONS:
            raise ConfigurationError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
        if not (np.isfinite(ramp_speed) and ramp_speed > 0.0):
            raise ConfigurationError(f"ramp_speed must be > 0 m/s, got {ramp_speed!r}")
        sign = 1.0 if direction == DIRECTIONS[0] else -1.0
        return replace(self, ramp_rate=sign * ramp_speed)

    def require_resolution(self, resolution_hz: float) -> None:
        """Raise :class:`ConfigurationError` if :math:`f_s/N` exceeds ``resolution_hz``."""
        if self.resolution_hz > resolution_hz:
            n_min = int(2 * np.ceil(self.fs / resolution_hz / 2))
            raise ConfigurationError(
                f"excitation too short: a TSP period of {self.n_period} samples at "
                f"{self.fs:g} Hz ({self.period_s:g} s) resolves {self.resolution_hz:.4g} Hz, "
                f"coarser than the requested {resolution_hz:.4g} Hz; use n_period >= {n_min}")

    def to_dict(self) -> dict:
        """The design as a TOML-ready dictionary (SI units in the key names)."""
        return {"fs_hz": float(self.fs), "n_period": int(self.n_period),
                "stretch": float(self.stretch), "amplitude_m": float(self.amplitude),
                "n_periods": int(self.n_periods), "n_settle": int(self.n_settle),
                "offset_m": float(self.offset), "ramp_rate_m_s": float(self.ramp_rate),
                "f_max_hz": float(self.n_band * self.resolution_hz)}
