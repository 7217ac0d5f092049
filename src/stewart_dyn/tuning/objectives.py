r"""The scores :math:`S` the GA's fitness :math:`f = W/(1 + S)` (Eq. 20) can use.

``"sliding"`` (Eq. 19, the paper's)
    :math:`S_e = \sum_k\sum_j |\hat s_j(t_k)|` (m/s): the controller's *estimate*
    :math:`\hat s = \dot{\hat e} + c\,\hat e`, scaled by each individual's own
    :math:`c = \lambda_d`, with no effort term. It rewards what the observer believes,
    so it cannot see an error the estimate misses (a delay, a sluggish observer), and a
    smaller :math:`c` shrinks the score by itself.
``"tracking"`` (a simulation-study option)
    The same sum on :math:`\dot e + c_0 e` of the *true* leg error, :math:`c_0` =
    :data:`TRACKING_SLOPE` fixed; a rig cannot compute it.
``"measured"``: what a rig measures
    :math:`S_m = \sum_k\sum_j |\dot e^m_{j,k} + c_0 e^m_{j,k}|` (m/s) with the measured
    tracking error :math:`e^m_k = y_k - l_{d,k}` (reading minus reference at the reading's
    instant) and its backward difference :math:`\dot e^m_k = (e^m_k - e^m_{k-1})/\Delta t`
    (the first scored sample differences with the last sample of the hold). :math:`c_0`
    is fixed, so the score does not shrink with the individual's :math:`c`. The noise of
    the reading enters, as it does on a rig: the difference amplifies white noise
    :math:`\sigma_y` to :math:`\sqrt 2\sigma_y/\Delta t`, whose mean magnitude
    :math:`2\sigma_y/(\sqrt\pi\Delta t)` (2.3 mm/s for 20 um at 100 Hz) sets a floor of
    :math:`S_m` that no design removes (every individual sees the same noise: common random
    numbers); designs differ by the error and by the noise they feed back.
``"measured_effort"``: measured error plus input activity
    :math:`S_{mu} = S_m + w\,\mathrm{TV}(u)`,
    :math:`\mathrm{TV}(u) = \sum_k\sum_j |u_{j,k} - u_{j,k-1}|` (V) over the scored samples,
    :math:`w` = :data:`EFFORT_WEIGHT` (m/s)/V. Why a weighted sum with this weight: a
    command step :math:`\Delta u` accelerates the nominal leg by
    :math:`K_{SV}\Delta u/M_{TL}` and changes its velocity by
    :math:`K_{SV}\Delta t\,\Delta u/M_{TL}` within one sample; on the identified experiment
    model (:math:`K_{SV}/M_{TL}` = 0.96 (m/s^2)/V, :math:`\Delta t` = 10 ms) that is
    0.0096 (m/s)/V, so :math:`w\,\mathrm{TV}(u)` is the velocity the command's jumps impose
    on the leg, in the units of the error term, and both sums run over the same samples.
    A fixed :math:`w` (not a normalization by a reference design) keeps the score of a
    design independent of the other individuals and of the run.
"""

from __future__ import annotations

import numpy as np

#: Slope :math:`c_0` (1/s) of the true- and measured-error objectives, Table 2's :math:`c`.
TRACKING_SLOPE = 20.0
#: :math:`w` ((m/s)/V) of ``"measured_effort"`` (module docstring).
EFFORT_WEIGHT = 0.01


def sliding_error(s: np.ndarray) -> np.ndarray:
    r"""Eq. 19: :math:`\sum_k\sum_j |s_j(t_k)|` (m/s) of each trajectory; ``s`` has shape
    ``(N, T, 6)`` (or ``(T, 6)``); returns ``(N,)`` (or a scalar array)."""
    return np.abs(np.asarray(s, dtype=float)).sum(axis=(-2, -1))


def measured_sliding(y: np.ndarray, ld: np.ndarray, dt: float, c0: float = TRACKING_SLOPE) -> np.ndarray:
    r""":math:`\dot e^m + c_0 e^m` (m/s), :math:`e^m = y - l_d`, backward difference along
    the time axis (-2), the first sample's difference taken as 0; shape of ``y``."""
    e = np.asarray(y, dtype=float) - np.asarray(ld, dtype=float)
    de = np.diff(e, axis=-2, prepend=e[..., :1, :]) / dt
    return de + c0 * e


def input_activity(u: np.ndarray) -> np.ndarray:
    r""":math:`\mathrm{TV}(u) = \sum_k\sum_j |u_{j,k} - u_{j,k-1}|` (V) of each trajectory,
    ``u`` of shape ``(N, T, 6)`` (differences within the given samples)."""
    return np.abs(np.diff(np.asarray(u, dtype=float), axis=-2)).sum(axis=(-2, -1))


def measured_score(y: np.ndarray, ld: np.ndarray, u: np.ndarray | None, dt: float, scored: slice | np.ndarray,
                   c0: float = TRACKING_SLOPE, weight: float = EFFORT_WEIGHT) -> np.ndarray:
    r""":math:`S_m` (``u is None``) or :math:`S_{mu} = S_m + w\,\mathrm{TV}(u)` (m/s) of each
    trajectory over the samples ``scored`` of the time axis (the difference of the first
    scored sample uses the sample before it)."""
    score = sliding_error(measured_sliding(y, ld, dt, c0)[..., scored, :])
    if u is not None:
        score = score + weight * input_activity(np.asarray(u)[..., scored, :])
    return score


__all__ = ["EFFORT_WEIGHT", "TRACKING_SLOPE", "input_activity", "measured_score", "measured_sliding",
           "sliding_error"]
