r"""Tracking, transient and disturbance metrics as free functions of sampled arrays.

Every function takes plain arrays (no rollout object), so each metric is tested against
hand-computed values (tests/test_metrics.py). Conventions: ``e`` is a leg-length error
:math:`e = l - l_d` (m) of shape ``(N, T, 6)`` (``N`` trajectories, ``T`` samples, six legs)
or ``(T, 6)``; ``t`` (s) the sample instants; results in mm, mm s and s as the names say.

* Offset and dynamic error apart (:func:`error_split`): per leg the mean over the motion
  :math:`\bar e_i = \frac1T\sum_k e_{k,i}` (the offset) and what remains,
  :math:`e - \bar e`, whose RMS is the dynamic error; :math:`\mathrm{RMS}^2 =
  \overline{\bar e^2} + \mathrm{RMS}_\mathrm{dyn}^2` exactly.
* Spread over noise seeds (:func:`spread`, :func:`summarize`, :func:`paired_difference`):
  median and the 5th-95th percentile interval (numpy's linear interpolation) over seeds; a
  difference between two runs counts when the 90 % interval of the paired per-seed
  differences excludes 0 (:func:`differs`).
* Disturbance windows (:func:`window_metrics`): the deviation :math:`d = e_\mathrm{dist} -
  e_\mathrm{undist}` of a run from the same run without the disturbance (same plant, same
  noise), judged in the window of each event by its peak, its integral of
  :math:`\|d\|_\infty` and the time it takes to return within :data:`RECOVERY_TOLERANCE`.
* Transients from an initial condition (:func:`transient_metrics`): the peak after the
  first zero crossing (overshoot), the peak after a stated window and the settling time,
  none of which counts the initial offset itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, cast

import numpy as np

from ..core.exceptions import InputError
from ..model.kinematics import jacobian

if TYPE_CHECKING:
    from ..model.platform import Platform
    from .simulate import RolloutResult

#: Percentiles (%) of the spread interval over noise seeds: a 90 % interval.
SPREAD_PERCENTILES = (5.0, 95.0)
#: Tolerance (m) of the recovery time after a disturbance event: 0.1 mm.
RECOVERY_TOLERANCE = 1e-4
#: Window (s) after the release of a transient after which :func:`transient_metrics`
#: takes the residual peak.
TRANSIENT_WINDOW = 1.0


def _batch(e: np.ndarray, name: str = "e") -> np.ndarray:
    """``e`` as ``(N, T, 6)`` floats (a ``(T, 6)`` array is one trajectory)."""
    a = np.asarray(e, dtype=float)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[2] != 6 or a.shape[1] == 0:
        raise InputError(f"{name} must have shape (N, T, 6) or (T, 6) with T >= 1, got {a.shape}")
    return a


def error_split(e: np.ndarray) -> dict[str, np.ndarray]:
    r"""RMS, peak, offset and dynamic error of every trajectory, ``(N,)`` arrays (mm).

    With :math:`\bar e_i` the mean of leg :math:`i` over the samples:

    * ``rms_error_mm``: :math:`\sqrt{\frac{1}{6T}\sum_{k,i} e_{k,i}^2}`;
    * ``peak_error_mm``: :math:`\max_{k,i} |e_{k,i}|`;
    * ``offset_mean_mm``: :math:`\frac16\sum_i |\bar e_i|` (the legs' mean absolute offset);
    * ``offset_worst_mm``: the signed :math:`\bar e_i` of the leg with the largest
      :math:`|\bar e_i|`;
    * ``dynamic_rms_mm``: :math:`\sqrt{\frac{1}{6T}\sum_{k,i} (e_{k,i} - \bar e_i)^2}`.

    Parameters
    ----------
    e : ndarray (N, T, 6) or (T, 6)
        Leg errors (m) over the samples to score (e.g. the motion).
    """
    a = _batch(e)
    offset = a.mean(axis=1)                                      # (N, 6)
    worst = np.take_along_axis(offset, np.abs(offset).argmax(axis=1)[:, None], axis=1)[:, 0]
    return {"rms_error_mm": 1e3 * np.sqrt(np.mean(a**2, axis=(1, 2))),
            "peak_error_mm": 1e3 * np.abs(a).max(axis=(1, 2)),
            "offset_mean_mm": 1e3 * np.abs(offset).mean(axis=1),
            "offset_worst_mm": 1e3 * worst,
            "dynamic_rms_mm": 1e3 * np.sqrt(np.mean((a - offset[:, None]) ** 2, axis=(1, 2)))}


def percentiles(values: np.ndarray, q: tuple[float, ...]) -> tuple[float, ...]:
    """Percentiles ``q`` (%) of ``values`` (numpy's linear interpolation between order
    statistics); ``nan`` entries are ignored (all ``nan``: ``nan``), ``+inf`` entries count
    (a run that never recovers): a percentile interpolated towards one is ``inf``."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[~np.isnan(v)]
    if v.size == 0:
        return (float("nan"),) * len(q)
    finite = v[np.isfinite(v)]
    if finite.size == v.size:
        return tuple(float(x) for x in np.percentile(v, q))
    top = float(np.finfo(float).max)           # +inf as the largest float, mapped back below
    bound = finite.max() if finite.size else -np.inf
    return tuple(np.inf if x > bound else float(x) for x in np.percentile(np.where(v == np.inf, top, v), q))


def spread(values: np.ndarray) -> tuple[float, float, float]:
    """``(median, 5th, 95th percentile)`` of ``values`` over seeds (:data:`SPREAD_PERCENTILES`,
    :func:`percentiles`)."""
    med, lo, hi = percentiles(values, (50.0, *SPREAD_PERCENTILES))
    return med, lo, hi


def summarize(per_seed: dict[str, np.ndarray]) -> dict[str, float]:
    """Per metric ``name`` of ``per_seed`` (``(S,)`` arrays, one entry per noise seed) the
    median under ``name`` and the 90 % interval under ``name_p05``, ``name_p95``
    (:func:`spread`); ``status`` is summarized by its largest code (0: every seed ok)."""
    out: dict[str, float] = {}
    for name, values in per_seed.items():
        if name == "status":
            continue
        out[name], out[f"{name}_p05"], out[f"{name}_p95"] = spread(values)
    if "status" in per_seed:
        out["status"] = float(np.max(per_seed["status"]))
    return out


def paired_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    r"""Median and 90 % interval (:func:`spread`) of the per-seed differences
    :math:`a_s - b_s` of two runs that saw the same noise seeds ``s``; a run with one entry
    (a deterministic, noise-free run) is the same for every seed."""
    a, b = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape and 1 not in (a.size, b.size):
        raise InputError(f"paired difference of {a.size} and {b.size} seeds: the runs must share their seeds")
    return spread(a - b)


def differs(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two runs differ beyond the noise spread: the 90 % interval of the paired
    per-seed differences :math:`a_s - b_s` (:func:`paired_difference`) excludes 0."""
    _, lo, hi = paired_difference(a, b)
    return bool(lo > 0.0 or hi < 0.0)


def compared(a: np.ndarray, b: np.ndarray, unit: str = "mm", digits: int = 2) -> str:
    """Text for a stated difference of two runs' per-seed values: ``"a vs b"`` with the
    median difference and its 90 % interval, and ``"within the noise spread"`` where the
    interval contains 0 (:func:`differs`)."""
    ma, mb = np.median(a), np.median(b)
    mid, lo, hi = paired_difference(a, b)
    verdict = "beyond" if differs(a, b) else "within"
    return (f"{ma:.{digits}f} vs {mb:.{digits}f} {unit} (difference {mid:+.{digits}f}, 90 % interval "
            f"{lo:+.{digits}f} to {hi:+.{digits}f} {unit}: {verdict} the noise spread)")


def recovery_time(t: np.ndarray, d: np.ndarray, tolerance: float = RECOVERY_TOLERANCE) -> np.ndarray:
    r"""Time (s) from ``t[0]`` after which :math:`\|d_k\|_\infty \le` ``tolerance`` (m) for
    every later sample: ``t[j] - t[0]`` with ``j`` the sample after the last one outside
    the tolerance, 0 if none is outside, ``inf`` if the last sample is outside (no recovery
    within the window); ``(N,)`` for ``d`` of shape ``(N, T, 6)``."""
    a, t = _batch(d, "d"), np.asarray(t, dtype=float)
    outside = np.abs(a).max(axis=2) > tolerance                  # (N, T)
    out = np.zeros(a.shape[0])
    for n, row in enumerate(outside):
        if row.any():
            last = int(np.nonzero(row)[0][-1])
            out[n] = t[last + 1] - t[0] if last + 1 < len(t) else np.inf
    return out


def window_metrics(t: np.ndarray, d: np.ndarray, start: float, stop: float,
                   tolerance: float = RECOVERY_TOLERANCE) -> dict[str, np.ndarray]:
    r"""Metrics of the deviation ``d`` (m, ``(N, T, 6)``) in the window ``start <= t < stop`` (s).

    * ``peak_mm``: :math:`\max_{k,i} |d_{k,i}|`;
    * ``iae_mm_s``: :math:`\sum_k \|d_k\|_\infty\,\Delta t_k` (rectangle rule, :math:`\Delta
      t_k` the sample spacing), the integral of the worst leg's :math:`|d|`;
    * ``recovery_s``: :func:`recovery_time` from ``start`` to ``tolerance``.

    Raises
    ------
    InputError
        A window that holds no sample.
    """
    a, t = _batch(d, "d"), np.asarray(t, dtype=float)
    w = (t >= start - 1e-9) & (t < stop - 1e-9)
    if not w.any():
        raise InputError(f"disturbance window [{start:g}, {stop:g}) s holds no sample of t = "
                         f"[{t[0]:g}, {t[-1]:g}] s")
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    worst = np.abs(a[:, w]).max(axis=2)                          # (N, Tw)
    return {"peak_mm": 1e3 * worst.max(axis=1), "iae_mm_s": 1e3 * (worst * dt[w]).sum(axis=1),
            "recovery_s": recovery_time(t[w], a[:, w], tolerance)}


def first_crossing(e: np.ndarray) -> np.ndarray:
    r"""Per trajectory and leg the first sample index at which :math:`e` has left the sign
    of :math:`e_0` (reached 0 or the other side); ``T`` where it never does; ``(N, 6)``."""
    a = _batch(e)
    crossed = np.sign(a) != np.sign(a[:, :1])
    return np.where(crossed.any(axis=1), crossed.argmax(axis=1), a.shape[1])


def transient_metrics(t: np.ndarray, e: np.ndarray, *, window: float = TRANSIENT_WINDOW,
                      tolerance: float = 1e-3) -> dict[str, np.ndarray]:
    r"""A transient from an initial error, without counting the initial error itself.

    * ``overshoot_mm``: per leg the largest :math:`|e|` from the first zero crossing on
      (:func:`first_crossing`; 0 for a leg that never crosses), the largest over legs;
    * ``peak_after_window_mm``: :math:`\max |e|` over the samples ``t >= t[0] + window``;
    * ``settling_s``: :func:`recovery_time` to ``tolerance`` (m), from ``t[0]``.

    ``(N,)`` arrays; ``e`` (m) is ``(N, T, 6)`` from the release on.
    """
    a, t = _batch(e), np.asarray(t, dtype=float)
    k0 = first_crossing(a)                                       # (N, 6)
    after = np.arange(a.shape[1])[None, :, None] >= k0[:, None, :]
    late = t >= t[0] + window - 1e-9
    peak_late = 1e3 * np.abs(a[:, late]).max(axis=(1, 2)) if late.any() else np.full(a.shape[0], np.nan)
    return {"overshoot_mm": 1e3 * np.where(after, np.abs(a), 0.0).max(axis=(1, 2)),
            "peak_after_window_mm": peak_late, "settling_s": recovery_time(t, a, tolerance)}


def true_leg_velocity(result: RolloutResult) -> np.ndarray:
    r""":math:`\dot l = J(q)\dot q` (m/s) of every sample of a rollout, ``(N, T, 6)``."""
    q, qd = result.x[..., :6], result.x[..., 6:12]
    platform = cast("Platform", result.platform)          # the ClosedLoop's platform
    J = jacobian(platform, q.reshape(-1, 6)).reshape(q.shape + (6,))
    return np.einsum("ntij,ntj->nti", J, qd)


__all__ = ["RECOVERY_TOLERANCE", "SPREAD_PERCENTILES", "TRANSIENT_WINDOW", "compared", "differs", "error_split",
           "first_crossing", "paired_difference", "percentiles", "recovery_time", "spread", "summarize",
           "transient_metrics", "true_leg_velocity", "window_metrics"]
