r"""Exciting trajectories for the payload identification, and derivatives of recordings.

Trajectory: a periodic sum of sines per pose coordinate (period :math:`T = 1/f_0`),

.. math::

    q_i(t) = q_{0,i} + \sum_{k\in K} a_{ik}\sin(2\pi k f_0 t) + b_{ik}\cos(2\pi k f_0 t)

(m, rad), its rates and accelerations analytic. :func:`design_excitation` draws candidate
coefficients (:math:`a, b \sim N(0, 1/k^2)` per harmonic, per-axis scales), scales each
candidate to the largest amplitude that keeps every leg within ``stroke_fraction`` of its
half-stroke about mid-stroke, every leg speed below ``leg_speed`` and every angle within
the URDF's joint limits, and keeps the candidate with the smallest condition number of the
payload regressor :math:`W` on one period (in SI units by default, or column-equilibrated:
:func:`~stewart_dyn.identification.payload.regressor_condition`).

Derivatives of a recording (:func:`recording_derivatives`): the pose passes a zero-phase
Butterworth low-pass (order 4, ``scipy.signal.sosfiltfilt``); the rates and accelerations
are central differences of the filtered pose (``numpy.gradient``, second order), and
``trim`` seconds at each end (the filter's edge transients) are dropped. The leg forces are
not filtered: the least squares is linear in them, so their noise and their content above
the cut-off (the hydraulics' oscillations, uncorrelated with the regressor's band) average
out, where a filter would smear the seal friction's switch at a leg's reversal over the
neighbouring samples. Cut-off rule: :attr:`SumOfSines.cutoff`, three times the highest
excited frequency, below which the excitation passes with less than 0.1 % gain error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.signal

from ..core.exceptions import InputError
from ..model.kinematics import inverse_kinematics
from ..model.platform import POSE_JOINTS
from .payload import payload_regressor, platform_without_payload, regressor_condition

if TYPE_CHECKING:
    from ..model.platform import Platform

#: Per-axis amplitude scale of a candidate before the global scaling (m, m, m, rad, rad, rad).
AXIS_SCALE = np.array([0.05, 0.05, 0.05, 0.08, 0.08, 0.08])


@dataclass(frozen=True)
class SumOfSines:
    r"""A periodic pose trajectory (module docstring).

    Attributes
    ----------
    frequency : float
        Base frequency :math:`f_0` (Hz); the period is :math:`1/f_0`.
    harmonics : ndarray (K,) of int
        The excited multiples :math:`k` of :math:`f_0`.
    sine, cosine : ndarray (6, K)
        :math:`a_{ik}, b_{ik}` (m for x, y, z; rad for the angles).
    center : ndarray (6,)
        :math:`q_0` (m, rad).
    """

    frequency: float
    harmonics: np.ndarray
    sine: np.ndarray
    cosine: np.ndarray
    center: np.ndarray

    @property
    def period(self) -> float:
        """One period (s)."""
        return 1.0 / self.frequency

    @property
    def cutoff(self) -> float:
        """The recording filter's cut-off (Hz): three times the highest excited frequency."""
        return 3.0 * float(np.max(self.harmonics)) * self.frequency

    def scaled(self, factor: float) -> SumOfSines:
        """The same shape with every amplitude times ``factor``."""
        return SumOfSines(self.frequency, self.harmonics, factor * self.sine, factor * self.cosine, self.center)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""``(q, qd, qdd)`` at the instants ``t`` (s), each ``(T, 6)`` (m, rad; /s; /s^2)."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * np.pi * self.frequency * np.asarray(self.harmonics, float)
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        q = self.center + s @ self.sine.T + c @ self.cosine.T
        qd = (c * w) @ self.sine.T - (s * w) @ self.cosine.T
        qdd = -(s * w**2) @ self.sine.T - (c * w**2) @ self.cosine.T
        return q, qd, qdd


def excitation_margin(plat: Platform, traj: SumOfSines, t: np.ndarray, *, stroke_fraction: float,
                      leg_speed: float) -> float:
    r"""The largest of the three usage ratios over the instants ``t`` (<= 1 is feasible):
    leg excursion from mid-stroke over ``stroke_fraction`` of the half-stroke, leg speed
    :math:`|J\dot q|` over ``leg_speed`` (m/s), and each angle over its URDF joint limit."""
    q, qd, _ = traj.sample(t)
    l = inverse_kinematics(plat, q)
    half = 0.5 * (plat.stroke[:, 1] - plat.stroke[:, 0])
    mid = 0.5 * (plat.stroke[:, 1] + plat.stroke[:, 0])
    stroke = np.max(np.abs(l - mid) / (stroke_fraction * half))
    speed = np.max(np.abs(np.einsum("nij,nj->ni", plat.jacobian(q), qd))) / leg_speed
    model = plat.model
    angles = 0.0
    for k, name in enumerate(POSE_JOINTS[3:], start=3):
        idx = model.idx_qs[model.getJointId(name)]
        lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        angles = max(angles, float(np.max(np.abs(2.0 * q[:, k] - lo - hi) / (hi - lo))))
    return float(max(stroke, speed, angles))


def _fit_to_limits(plat, traj, t, stroke_fraction, leg_speed) -> SumOfSines:
    """``traj`` scaled (bisection) to the largest amplitude within the limits."""
    lo, hi = 0.0, 1.0
    while excitation_margin(plat, traj.scaled(hi), t, stroke_fraction=stroke_fraction, leg_speed=leg_speed) < 1:
        lo, hi = hi, 2 * hi
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        ok = excitation_margin(plat, traj.scaled(mid), t, stroke_fraction=stroke_fraction, leg_speed=leg_speed) <= 1
        lo, hi = (mid, hi) if ok else (lo, mid)
    return traj.scaled(lo)


@dataclass(frozen=True)
class ExcitationDesign:
    """The chosen trajectory, its condition numbers over one period (equilibrated :math:`W`,
    and raw, SI units) and those of every candidate, ``candidates (n, 2)`` (equilibrated, raw)."""

    trajectory: SumOfSines
    condition: float
    condition_raw: float
    candidates: np.ndarray


def design_excitation(plat: Platform, *, frequency: float = 0.4, harmonics: tuple[int, ...] = (1, 2, 3, 5, 7),
                      stroke_fraction: float = 0.7, leg_speed: float = 0.25, candidates: int = 30,
                      samples: int = 200, seed: int = 0, criterion: str = "raw") -> ExcitationDesign:
    r"""Choose a :class:`SumOfSines` about the home pose that minimizes the equilibrated
    condition number of the payload regressor (module docstring).

    Parameters
    ----------
    plat : Platform
    frequency : float
        :math:`f_0` (Hz), > 0.
    harmonics : tuple of int
        Excited multiples of :math:`f_0` (>= 1).
    stroke_fraction : float
        Usable fraction (0, 1] of each leg's half-stroke about mid-stroke.
    leg_speed : float
        Leg speed limit (m/s), > 0 (the valve's no-load speed is 0.45 m/s).
    candidates, samples : int
        Random candidates (>= 1) and instants per period (>= 20) of the search.
    seed : int
        Random stream of the candidates.
    criterion : {"raw", "equilibrated"}
        The condition number minimized: of :math:`W` in SI units (the literature's, it
        rewards the rotational accelerations the inertia needs) or of the column-equilibrated
        :math:`W` (unit-free); both are reported.
    """
    if criterion not in ("raw", "equilibrated"):
        raise InputError(f"design_excitation: criterion {criterion!r} must be 'raw' or 'equilibrated'")
    if not frequency > 0 or not leg_speed > 0 or not 0 < stroke_fraction <= 1:
        raise InputError(f"design_excitation: frequency {frequency} Hz and leg_speed {leg_speed} m/s must be > 0, "
                         f"stroke_fraction {stroke_fraction} in (0, 1]")
    k = np.asarray(harmonics, dtype=int)
    if k.ndim != 1 or len(k) == 0 or k.min() < 1 or candidates < 1 or samples < 20:
        raise InputError(f"design_excitation: harmonics {harmonics} must be integers >= 1, candidates "
                         f"{candidates} >= 1, samples {samples} >= 20")
    rng = np.random.default_rng(seed)
    t = np.arange(samples) / (samples * frequency)
    bare = platform_without_payload(plat)
    best: tuple[SumOfSines, float, float] | None = None
    conds: list[tuple[float, float]] = []
    pick = 1 if criterion == "raw" else 0
    for _ in range(candidates):
        scale = AXIS_SCALE[:, None] / k[None, :]
        shape = SumOfSines(frequency, k, rng.normal(size=(6, len(k))) * scale,
                           rng.normal(size=(6, len(k))) * scale, np.array(plat.home_pose))
        traj = _fit_to_limits(plat, shape, t, stroke_fraction, leg_speed)
        cond, cond_raw, _ = regressor_condition(payload_regressor(bare, *traj.sample(t)))
        conds.append((cond, cond_raw))
        if best is None or conds[-1][pick] < (best[1], best[2])[pick]:
            best = (traj, cond, cond_raw)
    assert best is not None
    return ExcitationDesign(best[0], best[1], best[2], np.array(conds))


def recording_derivatives(t: np.ndarray, q: np.ndarray, leg_forces: np.ndarray, *, cutoff: float,
                          trim: float | None = None) -> dict[str, np.ndarray]:
    r"""Filtered pose, its rates and accelerations, and the leg forces of a recording at the
    same (trimmed) instants (module docstring).

    Parameters
    ----------
    t : ndarray (T,)
        Uniformly spaced instants (s).
    q, leg_forces : ndarray (T, 6)
        Recorded pose (m, rad) and leg forces (N).
    cutoff : float
        Low-pass cut-off (Hz), below the Nyquist frequency (e.g. :attr:`SumOfSines.cutoff`).
    trim : float, optional
        Seconds dropped at each end (default: 3 / cutoff).

    Returns
    -------
    dict with ``t, q, qd, qdd, leg_forces`` (the trimmed samples; the forces as recorded).
    """
    t = np.asarray(t, dtype=float)
    q, f = np.asarray(q, dtype=float), np.asarray(leg_forces, dtype=float)
    if t.ndim != 1 or len(t) < 30 or q.shape != (len(t), 6) or f.shape != (len(t), 6):
        raise InputError(f"recording: t (T,), q and leg_forces (T, 6) with T >= 30; got {t.shape}, {q.shape}, {f.shape}")
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(f)) or not np.all(np.isfinite(t)):
        raise InputError("recording: t, q or leg_forces has non-finite entries")
    dt = np.diff(t)
    if dt.min() <= 0 or (dt.max() - dt.min()) > 1e-6 * dt.mean():
        raise InputError(f"recording: time must be uniformly spaced, steps range {dt.min():.6g}..{dt.max():.6g} s")
    fs = 1.0 / dt.mean()
    if not 0 < cutoff < 0.5 * fs:
        raise InputError(f"recording: cutoff {cutoff} Hz must lie in (0, {0.5 * fs:.6g}) Hz (Nyquist)")
    qf = scipy.signal.sosfiltfilt(scipy.signal.butter(4, cutoff, fs=fs, output="sos"), q, axis=0)
    qd = np.gradient(qf, dt.mean(), axis=0, edge_order=2)
    qdd = np.gradient(qd, dt.mean(), axis=0, edge_order=2)
    n_trim = int(np.ceil((3.0 / cutoff if trim is None else trim) * fs))
    if len(t) - 2 * n_trim < 30:
        raise InputError(f"recording: {len(t)} samples leave fewer than 30 after trimming {n_trim} at each end")
    keep = slice(n_trim, len(t) - n_trim)
    return {"t": t[keep], "q": qf[keep], "qd": qd[keep], "qdd": qdd[keep], "leg_forces": f[keep]}


__all__ = ["AXIS_SCALE", "SumOfSines", "ExcitationDesign", "excitation_margin", "design_excitation",
           "recording_derivatives"]
