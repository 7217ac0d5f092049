r"""SMC vs SMCSPO on the simulated platforms (the paper's Sec. 4.2-4.3, Figs. 7-10).

Protocol (docs/design.md, "Evaluation protocol"). Every run holds the platform at home under
its own controller for the reference's hold (3 s in the packaged scenario: eleven time
constants of the slowest closed-loop pole of the Eq. 18 design, -3.8 rad/s), then tracks
the Fig. 6 motion; metrics cover the motion only (:attr:`LegReference.motion`). Both
plants start alike: at rest at home, the cylinders carrying no load (Eq. 23 has no state
that could carry it; the servo-hydraulic chambers start balanced at zero force), so each
controller picks the platform's weight up during the hold.

Runs (:data:`RUNS`), each a :class:`Run`: the SMC of Eq. 27 with its two velocity
estimates (the raw backward difference, and the first-order filtered one whose time
constant follows :func:`~stewart_dyn.control.design.smc_velocity_time_constant`), and
SMCSPO with and without perturbation compensation. Diagnostic runs isolate causes: an
ideal sensor (no noise, quantization or delay), no sample delay, and a controller whose
nominal model has only the expansion column (what the identified retraction values do).
All trajectories of a run are one compiled batch.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from .options import ControllerName, DesignMode
from .control import build_controller, gains_from_lambda
from .control.controllers import smc_velocity_time_constant
from .control.design import Gains
from .hydraulics.direction import DEFAULT_HYSTERESIS, initial_direction, motion_direction
from .nominal import NominalModel
from .plant import PlantConfig, SensorModel
from .progress import messages
from .progress import progress as progress_bar
from .scenario import DesignSection
from .simulate import ClosedLoop, RolloutResult
from .trajectory import LegReference

if TYPE_CHECKING:
    from .platform import Platform


@dataclass(frozen=True)
class Run:
    r"""One evaluated configuration of a controller on a plant.

    Attributes
    ----------
    controller : str
        ``"smc"`` or ``"smcspo"``.
    beta : float
        Perturbation compensation of Eq. 15 (SMCSPO), -.
    filtered_velocity : bool
        SMC: first-order filtered velocity (:func:`smc_velocity_time_constant`) instead of
        the raw backward difference.
    lambda_d : float or None
        Design pole (rad/s); ``None``: the design's.
    sensor : SensorModel or None
        Replaces the plant's sensor (e.g. ``SensorModel()``, ideal); ``None``: the plant's.
    delay_samples : int or None
        Replaces the plant sensor's sample delay; ``None``: the plant's.
    expansion_only : bool
        The controller's nominal model uses its expansion column in both directions.
    symmetric_valve : bool
        Simulation plant: the cylinder without a direction (Eq. 26,
        ``retraction_velocity_ratio=1``); the default simulation cylinder already is, so
        this matters for a flow-switched one only (use with ``expansion_only``).
    mode : str or None
        Design mode of :func:`~stewart_dyn.control.gains_from_lambda` (``"paper"``:
        Table 2); ``None``: the design's.
    nominal : NominalModel or None
        Replaces the plant's nominal model in the design (e.g. the analytic Eq. 25 split
        beside the identified one); ``None``: the one the evaluation is given.
    aligned_reference : bool
        The controller gets the reference delayed by the sensor's sample delay
        (:meth:`~stewart_dyn.trajectory.LegReference.delayed`), so that it compares each
        reading with the reference of the instant it was taken; metrics stay against the
        true reference. Without it a loop that drives a reading :math:`d` samples old to
        the current reference leads the motion by :math:`d` samples, an error of about
        :math:`\dot l_d\, d\, T`.
    deadband_compensation : bool
        The controller compensates the plant valve's dead band (inverse dead band of
        :mod:`stewart_dyn.control.deadband`, ``deadband_v`` from the valve's land overlap,
        :meth:`~stewart_dyn.control.design.Gains.with_valve_deadband`; 0.3 V for the
        proportional rig; none on the simulation plant).
    """

    controller: ControllerName
    beta: float = 1.0
    filtered_velocity: bool = False
    lambda_d: float | None = None
    sensor: SensorModel | None = None
    delay_samples: int | None = None
    expansion_only: bool = False
    symmetric_valve: bool = False
    mode: DesignMode | None = None
    nominal: NominalModel | None = field(default=None, compare=False)
    aligned_reference: bool = False
    deadband_compensation: bool = False

    def plant(self, config: PlantConfig) -> PlantConfig:
        """``config`` with this run's sensor and valve changes."""
        sensor = self.sensor if self.sensor is not None else config.sensor
        if self.delay_samples is not None:
            sensor = dataclasses.replace(sensor, delay_samples=self.delay_samples)
        cylinder = config.cylinder
        if self.symmetric_valve:
            cylinder = dataclasses.replace(cylinder, retraction_velocity_ratio=1.0)
        return dataclasses.replace(config, sensor=sensor, cylinder=cylinder)


logger = logging.getLogger(__name__)

#: The tracking table's runs: label -> Run.
RUNS: dict[str, Run] = {
    "SMC": Run("smc"),
    "SMC filtered": Run("smc", filtered_velocity=True),
    "SMCSPO": Run("smcspo"),
    "SMCSPO beta=0": Run("smcspo", beta=0.0),
    "SMCSPO paper design": Run("smcspo", mode="paper"),
}
#: Runs that isolate a cause: an ideal sensor, no sample delay, no retraction column, the
#: reference aligned with the sensor's delay.
DIAGNOSTIC_RUNS: dict[str, Run] = {
    "SMC ideal sensor": Run("smc", sensor=SensorModel()),
    "SMCSPO ideal sensor": Run("smcspo", sensor=SensorModel()),
    "SMCSPO no delay": Run("smcspo", delay_samples=0),
    "SMCSPO expansion only": Run("smcspo", expansion_only=True),
    "SMC aligned reference": Run("smc", aligned_reference=True),
    "SMCSPO aligned reference": Run("smcspo", aligned_reference=True),
}
#: The label of the second experiment rig (the high-bandwidth servo valve) in tables.
SERVO_RIG = "experiment, servo valve"
#: The second experiment rig, the high-bandwidth servo valve (designed on the analytic split:
#: its first-order P loop cannot be identified as Table 1 was): does the SMC chatter there?
SERVO_RIG_RUNS: dict[str, Run] = {
    "SMC": Run("smc"),
    "SMC filtered": Run("smc", filtered_velocity=True),
    "SMC ideal sensor": Run("smc", sensor=SensorModel()),
    "SMCSPO": Run("smcspo"),
    "SMCSPO aligned reference": Run("smcspo", aligned_reference=True),
}
#: Simulation plant only: the cylinder without a direction switch (Eq. 26; the default).
SYMMETRIC_RUNS: dict[str, Run] = {
    "SMCSPO symmetric valve": Run("smcspo", expansion_only=True, symmetric_valve=True),
}


@dataclass
class PlantEvaluation:
    """The runs of one plant: ``results[label]``, ``gains[label]``, ``metrics[label]``."""

    plant: str
    gains: dict = field(default_factory=dict)
    results: dict[str, RolloutResult] = field(default_factory=dict)
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)


def true_leg_velocity(result: RolloutResult) -> np.ndarray:
    r""":math:`\dot l = J(q)\dot q` (m/s) of every sample, ``(N, T, 6)``."""
    from .kinematics import jacobian
    q, qd = result.x[..., :6], result.x[..., 6:12]
    platform = cast("Platform", result.platform)          # the ClosedLoop's platform
    J = jacobian(platform, q.reshape(-1, 6)).reshape(q.shape + (6,))
    return np.einsum("ntij,ntj->nti", J, qd)


def true_direction(ld: np.ndarray, hysteresis: float = DEFAULT_HYSTERESIS) -> np.ndarray:
    r"""The direction of Eq. 23 (:func:`~stewart_dyn.hydraulics.direction.motion_direction`)
    of the true leg rates ``ld`` (m/s), ``(T, 6)``, sample by sample."""
    sigma = np.empty_like(ld)
    prev = initial_direction(ld[0])
    for k, v in enumerate(ld):
        prev = sigma[k] = motion_direction(prev, v, hysteresis)
    return sigma


def tracking_metrics(result: RolloutResult, gains: Gains | None = None) -> dict[str, float]:
    r"""Metrics of the first trajectory over the motion (the hold excluded).

    RMS and peak leg error (mm), RMS leg-rate error (mm/s), mean input total variation per
    leg (V), the fraction of samples in retraction and the fraction in which the
    controller's direction estimate equals the true direction (both by
    :func:`true_direction`), with ``gains`` the fractions of samples in which the observer
    saturation (:math:`|\tilde x_1| \ge \varepsilon_o`) and the controller saturation
    (:math:`|\hat s| \ge \varepsilon_s`) act, and the status code (0 ok).
    """
    m = result.reference.motion
    e = result.error[0][m]
    ld = true_leg_velocity(result)[0]
    sigma = true_direction(ld)[m]
    out = {"rms_error_mm": 1e3 * float(np.sqrt(np.mean(e**2))),
           "peak_error_mm": 1e3 * float(np.abs(e).max()),
           "rms_velocity_error_mm_s": 1e3 * float(np.sqrt(np.mean(
               (ld[m] - result.reference.velocity[0][m]) ** 2))),
           "input_total_variation_V": float(np.abs(np.diff(result.u[0][m], axis=0)).sum(axis=0).mean()),
           "retraction_fraction": float(np.mean(sigma == 0.0))}
    if "sigma_hat" in result.diag:
        out["direction_agreement"] = float(np.mean(result.diag["sigma_hat"][0][m] == sigma))
    if gains is not None:
        out.update(saturation_fractions(result, gains))
    out["status"] = float(result.status[0])
    return out


def saturation_fractions(result: RolloutResult, gains: Gains) -> dict[str, float]:
    r"""Fractions of the motion's samples (all legs) in which the observer saturation of
    Eq. 16 (:math:`|\tilde x_1| \ge \varepsilon_o`) and the controller saturation of
    Eq. 12 (:math:`|\hat s| \ge \varepsilon_s`) act (``nan`` where a run has none)."""
    m = result.reference.motion
    out = {}
    for key, name, layer in (("observer_saturated", "x1_tilde", gains.eps_o),
                             ("controller_saturated", "s_hat", gains.eps_s)):
        values = result.diag.get(name)
        out[key] = float(np.mean(np.abs(values[0][m]) >= layer)) if values is not None else float("nan")
    return out


def actual_perturbation(result: RolloutResult, alpha3: float) -> np.ndarray:
    r"""The true perturbation of Eq. 6b, :math:`\Psi = \ddot l - \alpha_3\bar u` (m/s^2),
    with :math:`\ddot l` the central difference of the true leg rates and :math:`\bar u` the
    applied decoupled input (diagnostic ``ubar``); ``(T, 6)`` of the first trajectory."""
    ld = true_leg_velocity(result)[0]
    ldd = np.gradient(ld, result.t, axis=0)
    return ldd - alpha3 * result.diag["ubar"][0]


def expansion_only(nominal: NominalModel) -> NominalModel:
    """``nominal`` with its expansion column used for both directions."""
    m_tl, c_tl, k_sv = (np.repeat(getattr(nominal, t)[:, :1], 2, axis=1) for t in ("m_tl", "c_tl", "k_sv"))
    return NominalModel(m_tl, c_tl, k_sv, source=f"{nominal.source}, expansion column only")


def run_gains(run: Run, design: DesignSection, nominal: NominalModel, dt: float) -> Gains:
    """The Eq. 18 gains of ``run`` (the design's ``lambda_d``, ``eps_o``, ``eps_s``); a
    design that violates the robustness condition warns (:class:`RobustnessWarning`)."""
    lam = design.lambda_d if run.lambda_d is None else run.lambda_d
    tau_v = smc_velocity_time_constant(lam) if run.filtered_velocity else 0.0
    nominal = run.nominal if run.nominal is not None else nominal
    nom = expansion_only(nominal) if run.expansion_only else nominal
    mode = run.mode if run.mode is not None else design.mode
    return gains_from_lambda(lam, eps_o=design.eps_o, eps_s=design.eps_s, beta=run.beta, nominal=nom, dt=dt,
                             tau_v=tau_v, mode=mode)


def evaluate_plant(platform, config: PlantConfig, nominal: NominalModel, design: DesignSection,
                   reference: LegReference, *, runs: dict[str, Run] | None = None,
                   q0: np.ndarray | None = None, progress=None, label: str | None = None
                   ) -> PlantEvaluation:
    """Run every entry of ``runs`` (default :data:`RUNS`) on ``config`` (noise seed 1),
    starting at the pose ``q0`` (default: on the reference). One line per run to
    ``progress`` (a callable; default the module's logger, :func:`~stewart_dyn.progress.messages`)
    and a bar where the application enables bars (:mod:`stewart_dyn.progress`).
    ``label`` names the plant in tables (default ``config.kind``)."""
    out = PlantEvaluation(plant=config.kind if label is None else label)
    runs = RUNS if runs is None else runs
    log = messages(progress, logger)
    bar = progress_bar(runs.items(), total=len(runs), desc=f"{out.plant} runs", unit="run",
                       enabled=None)
    for label, run in bar:
        gains = run_gains(run, design, nominal, config.control_dt)
        plant = run.plant(config)
        if run.deadband_compensation and plant.kind == "experiment":
            gains = gains.with_valve_deadband(plant.hydraulics)
        loop = ClosedLoop(platform, plant, build_controller(run.controller, gains), block=1)
        seen = reference.delayed(plant.sensor.delay_samples) if run.aligned_reference else reference
        result = dataclasses.replace(loop.run(seen, q0=q0, seed=1), reference=reference)
        out.results[label], out.gains[label] = result, gains
        out.metrics[label] = tracking_metrics(result, gains)
        m = out.metrics[label]
        log(f"  {out.plant:10s} {label:22s} rms {m['rms_error_mm']:6.2f} mm, peak "
            f"{m['peak_error_mm']:6.2f} mm, input TV {m['input_total_variation_V']:8.2f} V, "
            f"{result.status_text()[0]}")
    return out


#: A start away from the reference (:func:`evaluate_offset_start`): where the saturations act.
OFFSET_RUNS: dict[str, Run] = {
    "SMC filtered": Run("smc", filtered_velocity=True),
    "SMCSPO": Run("smcspo"),
    "SMCSPO paper design": Run("smcspo", mode="paper"),
}


def evaluate_offset_start(platform, config: PlantConfig, nominal: NominalModel, design: DesignSection, *,
                          offset: float = -0.04, duration: float = 3.0, progress=None) -> PlantEvaluation:
    """:data:`OFFSET_RUNS` holding home after a start ``offset`` m in heave away from it
    (the platform released 40 mm low), so that the observer and controller errors start
    far outside their boundary layers."""
    from .trajectory import hold
    ref = hold(platform, np.arange(0.0, duration + 0.5 * config.control_dt, config.control_dt))
    q0 = platform.home_pose + np.array([0.0, 0.0, offset, 0.0, 0.0, 0.0])
    return evaluate_plant(platform, config, nominal, design, ref, runs=OFFSET_RUNS, q0=q0,
                          progress=progress)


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
    """First instant (s) after which every leg stays within ``tolerance`` (m) of the reference."""
    outside = np.abs(result.error[0]).max(axis=1) > tolerance
    if not outside.any():
        return float(result.t[0])
    last = int(np.nonzero(outside)[0][-1])
    return float(result.t[last + 1]) if last + 1 < len(result.t) else float("inf")


__all__ = ["Run", "RUNS", "OFFSET_RUNS", "evaluate_offset_start", "settling_time", "lead_coefficient",
           "saturation_fractions", "DIAGNOSTIC_RUNS", "SYMMETRIC_RUNS", "SERVO_RIG", "SERVO_RIG_RUNS", "PlantEvaluation",
           "evaluate_plant", "tracking_metrics",
           "true_leg_velocity", "true_direction", "actual_perturbation", "expansion_only"]
