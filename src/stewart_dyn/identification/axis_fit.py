r"""Inverse-dynamics least squares for one position-controlled axis.

Model (one axis or cylinder, SI units)

.. math::

    m\,\ddot x + c\,\dot x + f_c\,\mathrm{sign}(\dot x) + f_0 = k\,u(t - d\,T_s)

with :math:`m` (kg), :math:`c` (N s/m), Coulomb friction :math:`f_c` (N), offset
:math:`f_0` (N: gravity, a feed-forward, a valve's null bias), input gain :math:`k` (N per
unit of :math:`u`) and an input delay of :math:`d` samples. Without a known :math:`k` the
fit is per unit gain (:math:`k = 1`: :math:`m/k, c/k, f_c/k, f_0/k`), which is what the
controller design needs (it uses :math:`M_{TL}/K_{SV}`, :math:`C_{TL}/K_{SV}`). For a
hydraulic cylinder of Eq. 25, :math:`m = M_{TL}`, :math:`c = C_{TL}`, :math:`k = K_{SV}`.

Method (:func:`fit_inverse_dynamics`)
-------------------------------------
1. Cut-off from the data (:func:`choose_cutoff`): the Welch PSD :math:`P(f)` of the detrended
   position, its noise floor :math:`P_n` the median over :math:`[0.6, 1] f_N`; the cut-off
   :math:`f_{cut}` is the highest frequency with :math:`P(f) > 10\,P_n` (10 dB above the
   floor), clipped to :math:`[4 \Delta f, 0.4 f_N]` (:math:`f_N` the Nyquist frequency,
   :math:`\Delta f` the PSD's resolution).
2. Position **and input** through the same zero-phase Butterworth low-pass (4th order,
   forward-backward, :func:`scipy.signal.sosfiltfilt`), so that the filtered signals obey
   the same linear equation; central differences
   :math:`\dot x_k = (x_{k+1} - x_{k-1})/2T_s`, :math:`\ddot x_k = (x_{k+1} - 2x_k + x_{k-1})/T_s^2`.
3. Rows dropped: :math:`\lceil f_s / f_{cut}\rceil` samples at each end (filter transients),
   flagged samples (clipping, saturation), and :math:`|\dot x| < v_{min}`,
   :math:`v_{min} = \max(3\sigma_v, 10^{-3}\max|\dot x|)` with the velocity noise
   :math:`\sigma_v^2 = P_n (2\pi)^2 f_{cut}^3 / 3` (the sign is unreliable there and a
   sticking axis does not obey the model); then decimation by
   :math:`D = \max(1, \lfloor f_s / 4 f_{cut} \rfloor)` (the rows of a low-passed signal are
   correlated; decimated, the residual is closer to white and the standard deviations honest).
4. Least squares :math:`k u = \Phi\theta`, :math:`\Phi = [\ddot x, \dot x, \mathrm{sign}\,\dot x, 1]`,
   with columns scaled to unit norm; condition number :math:`\kappa` of the scaled
   :math:`\Phi`; :math:`\mathrm{cov}\,\theta = \hat\sigma^2 (\Phi^T\Phi)^{-1}`,
   :math:`\hat\sigma^2 = \|r\|^2/(N - p)`; relative residual :math:`\|r\|/\|ku\|`.
5. The delay :math:`d \in [0, d_{max}]` is the one with the smallest residual.

Assumptions: rigid axis (no resonance below :math:`f_{cut}`), constant parameters, white
sensor noise. Moving one way only, :math:`\mathrm{sign}\,\dot x` is constant and :math:`f_c`
cannot be told from :math:`f_0`: the fit then drops :math:`f_c`, reports
:math:`f_0 + f_c\,\mathrm{sign}\,\dot x` as :math:`f_0` and flags ``one_direction``.
Too little excitation (:math:`\kappa >` :data:`COND_LIMIT` or a relative standard deviation
of :math:`m` above :data:`REL_STD_LIMIT`) raises
:class:`~stewart_dyn.exceptions.IdentificationError` naming :math:`\kappa` and what is missing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, sosfiltfilt, welch

from ..core.exceptions import ConfigurationError, IdentificationError
from .recordings import AxisRecording

__all__ = ["AxisFit", "COND_LIMIT", "NAMES", "REL_STD_LIMIT", "choose_cutoff", "derivatives",
           "fit_inverse_dynamics", "lowpass", "units"]

#: Parameter names, in the order of :math:`\theta`.
NAMES = ("m", "c", "f_c", "f_0")
#: Condition number of the column-scaled regressor above which the fit is refused.
COND_LIMIT = 1e3
#: Relative standard deviation of m above which the fit is refused.
REL_STD_LIMIT = 0.25
_MISSING = {"m": "acceleration: excite faster (frequencies near or above the axis's bandwidth)",
            "c": "velocity of varying size: excite over a wider band",
            "f_c": "motion in both directions at different speeds",
            "f_0": "a mean level: a longer record"}


def units(per_unit_gain: bool) -> dict[str, str]:
    """Units of :data:`NAMES` (``U`` the input's unit when the fit is per unit gain)."""
    if per_unit_gain:
        return {"m": "U s^2/m", "c": "U s/m", "f_c": "U", "f_0": "U"}
    return {"m": "kg", "c": "N s/m", "f_c": "N", "f_0": "N"}


@dataclass(frozen=True)
class AxisFit:
    r"""Identified axis parameters (one method), SI or per unit gain (:func:`units`).

    Attributes
    ----------
    method : str
        ``"inverse dynamics"`` or ``"output error"``.
    theta, std : dict of float
        :data:`NAMES` -> value, standard deviation (``f_c`` is 0 with std 0 when flagged
        ``one_direction``).
    input_gain : float or None
        :math:`k` (N per unit) if given; None means per unit gain.
    delay_samples : int
        Input delay :math:`d`.
    cutoff_hz, decimation, v_min : float, int, float
        Pre-processing chosen from the data (Hz, -, m/s).
    cond : float
        Condition number of the column-scaled regressor (or Jacobian).
    rel_residual : float
        :math:`\|r\|/\|y\|` of the method's own residual (force or position).
    n_used : int
        Rows (samples) the fit used.
    flags : tuple of str
        ``one_direction``, ``position_clipped``, ``input_saturated``, ``negative_damping``, ...
    """

    method: str
    theta: dict[str, float]
    std: dict[str, float]
    input_gain: float | None
    delay_samples: int
    cutoff_hz: float
    decimation: int
    v_min: float
    cond: float
    rel_residual: float
    n_used: int
    flags: tuple[str, ...] = ()
    notes: dict[str, float] = field(default_factory=dict)

    @property
    def per_unit_gain(self) -> bool:
        """True when no input gain was given (values are per unit gain)."""
        return self.input_gain is None

    @property
    def vector(self) -> np.ndarray:
        """:math:`\\theta` as an array in the order of :data:`NAMES`."""
        return np.array([self.theta[k] for k in NAMES])

    def summary(self) -> str:
        """One line per parameter with unit and standard deviation."""
        u = units(self.per_unit_gain)
        gain = "per unit input gain (m/k, c/k, ...)" if self.per_unit_gain else \
            f"input gain k = {self.input_gain:g} N/unit"
        rows = [f"{self.method}: {gain}, delay {self.delay_samples} samples, cut-off "
                f"{self.cutoff_hz:.3g} Hz, condition number {self.cond:.3g}, relative residual "
                f"{self.rel_residual:.3g}" + (f", flags: {', '.join(self.flags)}" if self.flags else "")]
        rows += [f"  {k:4s} = {self.theta[k]:12.6g} +- {self.std[k]:.3g} {u[k]}" for k in NAMES]
        return "\n".join(rows)


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass (forward-backward) of ``x``."""
    sos = butter(4, cutoff_hz, fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, x)


def choose_cutoff(position: np.ndarray, dt: float) -> tuple[float, float]:
    """``(f_cut (Hz), noise floor P_n (m^2/Hz))`` by the rule of the module docstring."""
    t = np.arange(position.size)
    detrended = position - np.polyval(np.polyfit(t, position, 1), t)
    f, p = welch(detrended, fs=1.0 / dt, nperseg=min(position.size, 1024))
    f_nyq = 0.5 / dt
    floor = float(np.median(p[f >= 0.6 * f_nyq]))
    above = np.flatnonzero(p > 10.0 * floor)
    f_cut = float(f[above[-1]]) if above.size else 0.0
    return float(np.clip(f_cut, 4.0 * f[1], 0.4 * f_nyq)), floor


def derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Central differences :math:`(\dot x, \ddot x)` (edges repeated; they are dropped later)."""
    v = np.empty_like(x)
    a = np.empty_like(x)
    v[1:-1] = (x[2:] - x[:-2]) / (2 * dt)
    a[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    v[0], v[-1], a[0], a[-1] = v[1], v[-2], a[1], a[-2]
    return v, a


def _solve(phi: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, np.ndarray]:
    norms = np.linalg.norm(phi, axis=0)
    norms[norms == 0] = 1.0
    scaled = phi / norms
    sv = np.linalg.svd(scaled, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    theta_s, *_ = np.linalg.lstsq(scaled, y, rcond=None)
    theta = theta_s / norms
    r = y - phi @ theta
    dof = max(phi.shape[0] - phi.shape[1], 1)
    sigma2 = float(r @ r) / dof
    cov = sigma2 * np.linalg.pinv(phi.T @ phi)
    rel = float(np.linalg.norm(r)) / max(float(np.linalg.norm(y)), 1e-300)
    return theta, np.sqrt(np.abs(np.diag(cov))), cond, rel, scaled


def _missing(scaled: np.ndarray, names: tuple[str, ...]) -> str:
    """What the weakest direction of the scaled regressor lacks."""
    _, _, vt = np.linalg.svd(scaled, full_matrices=False)
    weak = vt[-1]
    order = np.argsort(-np.abs(weak))
    involved = [names[i] for i in order if abs(weak[i]) > 0.3]
    return (f"the data do not separate {' from '.join(involved)}; add "
            + "; ".join(_MISSING[n] for n in involved))


def spectral_filter(x: np.ndarray, dt: float, cutoff_hz: float, *, order: int = 0,
                    hold: bool = False) -> np.ndarray:
    r"""Zero-phase low-pass (and ``order``-th derivative) in the frequency domain.

    On the even extension :math:`[x, \mathrm{reverse}(x)]` (no jump at the ends):
    :math:`X(f)\,|H(f)|^2\,(j2\pi f)^{order}` with the 4th-order Butterworth magnitude
    :math:`|H|^2 = 1/(1 + (f/f_{cut})^8)`, the gain of forward-backward filtering. ``hold``
    also applies the zero-order hold of a digital controller,
    :math:`\mathrm{sinc}(fT_s)\,e^{-j\pi fT_s}`: the staircase input as the axis feels it.
    """
    n = x.size
    ext = np.concatenate([x, x[::-1]])
    f = np.fft.rfftfreq(2 * n, dt)
    gain = (1.0 / (1.0 + (f / cutoff_hz) ** 8)).astype(complex)
    if hold:
        gain *= np.sinc(f * dt) * np.exp(-1j * np.pi * f * dt)
    if order:
        gain *= (2j * np.pi * f) ** order
    return np.fft.irfft(np.fft.rfft(ext) * gain, 2 * n)[:n]


def _rows(rec: AxisRecording, force: np.ndarray, cutoff: float, floor: float, delay: int,
          derivative: str):
    """Filtered regression rows for delay ``delay`` (see the module docstring, 2.-3.)."""
    dt = rec.dt
    if derivative == "central":
        v, a = derivatives(lowpass(rec.position, dt, cutoff), dt)
        y = lowpass(np.concatenate([force[:1], 0.5 * (force[1:] + force[:-1])]), dt, cutoff)
    else:
        v, a = (spectral_filter(rec.position, dt, cutoff, order=k) for k in (1, 2))
        y = spectral_filter(force, dt, cutoff, hold=True)
    sgn = spectral_filter(np.sign(v), dt, cutoff)           # the filtered friction column
    n = rec.n - delay
    a, v, sgn, y = a[delay:], v[delay:], sgn[delay:], y[:n]     # input at k acts at k + d
    valid = rec.valid[delay:] & rec.valid[:n]
    edge = math.ceil(2.0 / (cutoff * dt))
    valid[:edge] = valid[-edge:] = False
    sigma_v = math.sqrt(floor * (2 * math.pi) ** 2 * cutoff**3 / 3.0)
    v_min = max(3.0 * sigma_v, 1e-3 * float(np.max(np.abs(v[valid]))))
    slow = np.convolve((np.abs(v) < v_min).astype(float), np.ones(2 * edge + 1), "same") > 0
    keep = valid & ~slow                    # away from stops by the filter's length
    step = max(1, int(1.0 / (4.0 * cutoff * dt)))
    idx = np.flatnonzero(keep)[::step]
    return a[idx], v[idx], sgn[idx], y[idx], v_min, step


def fit_inverse_dynamics(rec: AxisRecording, force: np.ndarray, *, input_gain: float | None = None,
                         max_delay: int = 5, delay: int | None = None, cutoff_hz: float | None = None,
                         derivative: str = "spectral") -> AxisFit:
    r"""Inverse-dynamics least squares (module docstring).

    Parameters
    ----------
    rec : AxisRecording
        The recording (position used; ``valid`` masks flagged samples).
    force : ndarray, shape (n,)
        The input :math:`u` that drove the axis (recorded, or rebuilt from the reference
        by the stated controller, :func:`~.axis_sim.controller_input`); multiplied by
        ``input_gain`` when given.
    input_gain : float, optional
        :math:`k` (N per unit of u); None: per unit gain.
    max_delay : int
        Largest input delay tried (samples).
    delay : int, optional
        A known input delay (samples) instead of the scan (e.g. a rig's stated loop delay;
        an unmodelled lag, such as a valve's, otherwise reads as extra delay).
    cutoff_hz : float, optional
        Override of the cut-off rule (Hz).
    derivative : {"spectral", "central"}
        Derivatives of the filtered position in the frequency domain (exact within the band)
        or by central differences (their gains :math:`\sin\omega T_s/\omega T_s` and
        :math:`(2 - 2\cos\omega T_s)/(\omega T_s)^2` are 6 % and 3 % low at :math:`f_s/10`).

    Raises
    ------
    IdentificationError
        Too little excitation (condition number, relative standard deviation), too few rows.
    """
    if derivative not in ("spectral", "central"):
        raise ConfigurationError(f"derivative must be 'spectral' or 'central', got {derivative!r}")
    k = 1.0 if input_gain is None else float(input_gain)
    auto_cut, floor = choose_cutoff(rec.position, rec.dt)
    cutoff = auto_cut if cutoff_hz is None else float(cutoff_hz)
    best = None
    for d in (range(max_delay + 1) if delay is None else (int(delay),)):
        a, v, sgn_f, y, v_min, step = _rows(rec, k * np.asarray(force, float), cutoff, floor, d,
                                            derivative)
        if a.size < 20:
            raise IdentificationError(f"{rec.source}: only {a.size} samples move faster than "
                                      f"v_min = {v_min:.3g} m/s after filtering at {cutoff:.3g} Hz: "
                                      "too little motion to identify")
        sgn = np.sign(v)
        one_way = min(np.mean(sgn > 0), np.mean(sgn < 0)) < 0.02
        names = ("m", "c", "f_0") if one_way else NAMES
        cols = [a, v, np.ones_like(v)] if one_way else [a, v, sgn_f, np.ones_like(v)]
        theta, std, cond, rel, scaled = _solve(np.column_stack(cols), y)
        if best is None or rel < best[0]:
            best = (rel, d, names, theta, std, cond, scaled, v_min, step, a.size, one_way)
    assert best is not None                      # max_delay >= 0: the loop ran
    rel, d, names, theta, std, cond, scaled, v_min, step, n_used, one_way = best
    if cond > COND_LIMIT:
        raise IdentificationError(f"{rec.source}: too little excitation: condition number "
                                  f"{cond:.3g} of the scaled regressor (limit {COND_LIMIT:g}); "
                                  + _missing(scaled, names))
    values = dict(zip(names, theta.tolist()))
    stds = dict(zip(names, std.tolist()))
    if not abs(values["m"]) * REL_STD_LIMIT > stds["m"]:
        raise IdentificationError(
            f"{rec.source}: too little excitation: m = {values['m']:.4g} +- {stds['m']:.3g} "
            f"(relative standard deviation above {REL_STD_LIMIT:g}; condition number "
            f"{cond:.3g}); add {_MISSING['m']}")
    if values["m"] <= 0:
        raise IdentificationError(f"{rec.source}: identified m = {values['m']:.4g} <= 0 "
                                  f"(condition number {cond:.3g}): add {_MISSING['m']}")
    flags = list(rec.flags)
    if one_way:
        flags.append("one_direction")
        values["f_c"], stds["f_c"] = 0.0, 0.0
    if values["c"] < -2 * stds["c"]:
        flags.append("negative_damping")
    if values["f_c"] < -2 * stds["f_c"]:
        flags.append("negative_friction")
    return AxisFit("inverse dynamics", {n: values[n] for n in NAMES}, {n: stds[n] for n in NAMES},
                   input_gain, d, cutoff, step, v_min, cond, rel, n_used, tuple(flags),
                   {"noise_floor_m2_per_hz": floor, "auto_cutoff_hz": auto_cut})

