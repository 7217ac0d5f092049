r"""SMC vs SMCSPO on the simulated platforms (the paper's Sec. 4.2-4.3, Figs. 7-10).

For each plant the same gains (Eq. 18 at one :math:`\lambda_d`) drive the Fig. 6
reference with SMC (Eq. 27) and SMCSPO (Eqs. 10-15) with and without perturbation
compensation (:math:`\beta = 1, 0`), all trajectories in one compiled batch per
controller. The nominal models (Eq. 25) are: on the simulation plant the one identified
by signal compression; on the experiment plant (servo-hydraulic, flow-source valves)
the analytic split with the Eq. 23 cylinder matched to the valve's no-load velocity
(:meth:`~stewart_dyn.hydraulics.NominalCylinder.from_servo`, ``basis="velocity"``),
because the P loop of that plant is first order in the identification band.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .control import build_controller, gains_from_lambda
from .control.design import RobustnessWarning
from .plant import PlantConfig
from .simulate import ClosedLoop, RolloutResult
from .trajectory import LegReference

#: Runs of one plant: label -> (controller name, beta).
RUNS = {"SMC": ("smc", 1.0), "SMCSPO": ("smcspo", 1.0), "SMCSPO beta=0": ("smcspo", 0.0)}


@dataclass
class PlantEvaluation:
    """The runs of one plant: ``results[label]`` and ``metrics[label]``."""

    plant: str
    gains: dict
    results: dict[str, RolloutResult] = field(default_factory=dict)
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)


def tracking_metrics(result: RolloutResult, settle: float = 2.0) -> dict[str, float]:
    """RMS and peak leg error (mm), peak after ``settle`` s (mm), mean input total variation
    per leg (V), RMS velocity error (mm/s), status (0 ok)."""
    e = result.error[0]
    late = result.t >= result.t[0] + settle
    ld = true_leg_velocity(result)[0]
    return {"rms_error_mm": 1e3 * float(np.sqrt(np.mean(e**2))),
            "peak_error_mm": 1e3 * float(np.abs(e).max()),
            "peak_error_after_settle_mm": 1e3 * float(np.abs(e[late]).max()),
            "rms_velocity_error_mm_s": 1e3 * float(np.sqrt(np.mean((ld - result.reference.velocity[0]) ** 2))),
            "input_total_variation_V": float(np.abs(np.diff(result.u[0], axis=0)).sum(axis=0).mean()),
            "status": float(result.status[0])}


def true_leg_velocity(result: RolloutResult) -> np.ndarray:
    r""":math:`\dot l = J(q)\dot q` (m/s) of every sample, ``(N, T, 6)``."""
    from .kinematics import jacobian
    q, qd = result.x[..., :6], result.x[..., 6:12]
    J = jacobian(result.platform, q.reshape(-1, 6)).reshape(q.shape + (6,))
    return np.einsum("ntij,ntj->nti", J, qd)


def actual_perturbation(result: RolloutResult, alpha3: float) -> np.ndarray:
    r"""The true perturbation of Eq. 6b, :math:`\Psi = \ddot l - \alpha_3\bar u` (m/s^2),
    with :math:`\ddot l` the central difference of the true leg rates and :math:`\bar u` the
    applied decoupled input (diagnostic ``ubar``); ``(T, 6)`` of the first trajectory."""
    ld = true_leg_velocity(result)[0]
    ldd = np.gradient(ld, result.t, axis=0)
    return ldd - alpha3 * result.diag["ubar"][0]


def evaluate_plant(platform, config: PlantConfig, nominal, design: dict, reference: LegReference,
                   runs: dict = RUNS, progress=print) -> PlantEvaluation:
    """Run every controller of ``runs`` on ``config`` with the Eq. 18 gains of ``design``."""
    out = PlantEvaluation(plant=config.kind, gains={})
    for label, (name, beta) in runs.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RobustnessWarning)
            gains = gains_from_lambda(design["lambda_d"], design["eps_o"], design["eps_s"], beta,
                                      nominal, compensate_damping=design.get("compensate_damping", False))
        loop = ClosedLoop(platform, config, build_controller(name, gains), block=1)
        result = loop.run(reference, seed=1)
        out.results[label], out.gains[label] = result, gains
        out.metrics[label] = tracking_metrics(result)
        if progress:
            m = out.metrics[label]
            progress(f"  {config.kind:10s} {label:14s} rms {m['rms_error_mm']:6.2f} mm, peak "
                     f"{m['peak_error_mm']:6.2f} mm (after 2 s {m['peak_error_after_settle_mm']:6.2f}), "
                     f"input TV {m['input_total_variation_V']:8.2f} V, {result.status_text()[0]}")
    return out
