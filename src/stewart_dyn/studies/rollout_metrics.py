r"""Metrics of one closed-loop rollout (:class:`~stewart_dyn.sim.simulate.RolloutResult`) over
the motion: tracking and rate errors, input activity, the direction of Eq. 23 and its
estimate, the saturations of Eqs. 12 and 16, the robustness condition of Sec. 3.1, the true
perturbation of Eq. 6b, the lead of a delayed loop and the settling time. The array
formulas live in :mod:`stewart_dyn.sim.metrics`; the evaluation protocol that runs the rollouts
is :mod:`stewart_dyn.studies.evaluation`."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.gains import Gains
from ..core.options import ControllerName
from ..hydraulics.direction import DEFAULT_HYSTERESIS, initial_direction, motion_direction
from ..model.trajectory import LegReference
from ..sim.metrics import error_split, recovery_time, true_leg_velocity
from ..sim.simulate import RolloutResult



def true_direction(ld: np.ndarray, hysteresis: float = DEFAULT_HYSTERESIS) -> np.ndarray:
    r"""The direction of Eq. 23 (:func:`~stewart_dyn.hydraulics.direction.motion_direction`)
    of the true leg rates ``ld`` (m/s), ``(T, 6)``, sample by sample."""
    sigma = np.empty_like(ld)
    prev = initial_direction(ld[0])
    for k, v in enumerate(ld):
        prev = sigma[k] = motion_direction(prev, v, hysteresis)
    return sigma


def trajectory_metrics(result: RolloutResult, gains: Gains | None = None) -> dict[str, np.ndarray]:
    r"""Metrics of every trajectory over the motion (the hold excluded), ``(N,)`` arrays.

    RMS, peak, offset and dynamic leg error (mm, :func:`~stewart_dyn.sim.metrics.error_split`),
    RMS leg-rate error (mm/s), mean input total variation per leg (V,
    :math:`\frac16\sum_i\sum_k |u_{k+1,i} - u_{k,i}|`), the fraction of samples in
    retraction and the fraction in which the controller's direction estimate equals the
    true direction (both by :func:`true_direction`), with ``gains`` the saturation
    fractions (:func:`saturation_fractions`), and the status code (0 ok).
    """
    m = result.reference.motion
    ld = true_leg_velocity(result)
    sigma = true_direction(ld.transpose(1, 0, 2)).transpose(1, 0, 2)[:, m]     # all trajectories per step
    out = error_split(result.error[:, m])
    out["rms_velocity_error_mm_s"] = 1e3 * np.sqrt(np.mean((ld[:, m] - result.reference.velocity[:, m]) ** 2,
                                                           axis=(1, 2)))
    out["input_total_variation_V"] = np.abs(np.diff(result.u[:, m], axis=1)).sum(axis=1).mean(axis=1)
    out["retraction_fraction"] = np.mean(sigma == 0.0, axis=(1, 2))
    if "sigma_hat" in result.diag:
        out["direction_agreement"] = np.mean(result.diag["sigma_hat"][:, m] == sigma, axis=(1, 2))
    if gains is not None:
        out.update(saturation_fractions(result, gains))
    out["status"] = result.status.astype(float)
    return out


def tracking_metrics(result: RolloutResult, gains: Gains | None = None) -> dict[str, float]:
    """:func:`trajectory_metrics` of the first trajectory, as floats."""
    return {k: float(v[0]) for k, v in trajectory_metrics(result, gains).items()}


def saturation_fractions(result: RolloutResult, gains: Gains) -> dict[str, np.ndarray]:
    r"""Per trajectory the fractions of the motion's samples (all legs) in which the
    observer saturation of Eq. 16 (:math:`|\tilde x_1| \ge \varepsilon_o`) and the
    controller saturation of Eq. 12 (:math:`|\hat s| \ge \varepsilon_s`) act (``nan``
    where a run has none), ``(N,)``."""
    m = result.reference.motion
    out = {}
    for key, name, layer in (("observer_saturated", "x1_tilde", gains.eps_o),
                             ("controller_saturated", "s_hat", gains.eps_s)):
        values = result.diag.get(name)
        out[key] = (np.mean(np.abs(values[:, m]) >= layer, axis=(1, 2)) if values is not None
                    else np.full(result.status.shape, np.nan))
    return out


def robustness_flag(controller: ControllerName, gains: Gains) -> dict[str, float]:
    r"""The robustness condition of Sec. 3.1, :math:`K \ge k_1^2/\varepsilon_o`, of an
    SMCSPO design: ``robustness_ratio`` :math:`K\varepsilon_o/k_1^2` and
    ``robust_condition`` (1: holds, 0: violated); ``nan`` for the SMC (no observer)."""
    if controller != "smcspo":
        return {"robustness_ratio": float("nan"), "robust_condition": float("nan")}
    ratio = gains.robustness_ratio
    return {"robustness_ratio": float(ratio), "robust_condition": float(ratio >= 1.0 - 1e-12)}


def first_trajectory(result: RolloutResult, reference: LegReference | None = None) -> RolloutResult:
    """``result`` cut to its first trajectory (noise stream 0), what figures show, with
    ``reference`` (one trajectory; default the first of the result's)."""
    one = slice(0, 1)
    ref = result.reference if reference is None else reference
    return dataclasses.replace(
        result, y=result.y[one], l=result.l[one], u=result.u[one], leg_force=result.leg_force[one],
        diag={k: v[one] for k, v in result.diag.items()}, x=result.x[one], status=result.status[one],
        t_stop=result.t_stop[one],
        reference=ref if reference is not None else LegReference(ref.t, ref.position[one], ref.velocity[one],
                                                                 ref.acceleration[one], ref.holding_force[one]))


def actual_perturbation(result: RolloutResult, alpha3: float) -> np.ndarray:
    r"""The true perturbation of Eq. 6b, :math:`\Psi = \ddot l - \alpha_3\bar u` (m/s^2),
    with :math:`\ddot l` the central difference of the true leg rates and :math:`\bar u` the
    applied decoupled input (diagnostic ``ubar``); ``(T, 6)`` of the first trajectory."""
    ld = true_leg_velocity(result)[0]
    ldd = np.gradient(ld, result.t, axis=0)
    return ldd - alpha3 * result.diag["ubar"][0]


def lead_coefficient(result: RolloutResult, samples: int, dt: float) -> float:
    r"""Least-squares :math:`c` of :math:`e \approx c\,\dot l_d\,d\,T` over the motion of the
    first trajectory: how much of the tracking error is the lead of a loop that drives a
    reading ``samples`` (:math:`d`) periods ``dt`` (s) old to the current reference
    (1: all of it; ``nan`` without a delay)."""
    if samples == 0:
        return float("nan")
    m = result.reference.motion
    lead = result.reference.velocity[0][m] * samples * dt
    return float(np.sum(result.error[0][m] * lead) / np.sum(lead * lead))


def settling_time(result: RolloutResult, tolerance: float = 1e-3) -> float:
    """First instant (s) after which every leg of the first trajectory stays within
    ``tolerance`` (m) of the reference (:func:`~stewart_dyn.sim.metrics.recovery_time` from
    ``t[0]``; ``inf`` if the last sample is outside)."""
    return float(result.t[0] + recovery_time(result.t, result.error[:1], tolerance)[0])


__all__ = ["true_leg_velocity", "true_direction", "trajectory_metrics", "tracking_metrics", "saturation_fractions",
           "robustness_flag", "first_trajectory", "actual_perturbation", "lead_coefficient", "settling_time"]
