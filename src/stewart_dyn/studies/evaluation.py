r"""SMC vs SMCSPO on the simulated platforms (the paper's Sec. 4.2-4.3, Figs. 7-10).

Protocol (docs/design.md, "Evaluation protocol"). Every run holds the platform at home under
its own controller for the reference's hold (3 s in the packaged scenario: eleven time
constants of the slowest closed-loop pole of the Eq. 18 design, -3.8 rad/s), then tracks
the Fig. 6 motion; metrics cover the motion only (:attr:`LegReference.motion`). Both
plants start alike: at rest at home, the cylinders carrying no load (Eq. 23 has no state
that could carry it; the servo-hydraulic chambers start balanced at zero force), so each
controller picks the platform's weight up during the hold.

Runs (:data:`RUNS`), each a :class:`Run`: the SMC of Eq. 27 as a practitioner builds it,
with the model's gravity feed-forward where the plant's cylinders are force sources
(:meth:`Run.feeds_gravity_forward`), with its two velocity estimates (the raw backward
difference, and the first-order filtered one whose time constant follows
:func:`~stewart_dyn.control.design.smc_velocity_time_constant`), the bare Eq. 27 of the
paper (no feed-forward), and SMCSPO with and without perturbation compensation.
Diagnostic runs isolate causes: the SMC's gravity feed-forward forced on, an ideal sensor
(no noise or quantization), no loop delay, the delay as a stale sensor
(:class:`~stewart_dyn.sim.loop_delay.LoopDelay` placement ``"reading"``: the reference paired
with the reading, SMCSPO's one-step predictor, and the unpaired loops of earlier versions),
and a controller whose nominal model has only the expansion column (what the identified
retraction values do). All trajectories of a run are one compiled batch: the run over
:data:`EVALUATION_SEEDS` sensor-noise seeds (:func:`evaluate_run`), reported as medians
with 90 % intervals, the offset (mean error per leg) apart from the dynamic error
(:mod:`stewart_dyn.sim.metrics`).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from ..control import build_controller, gains_from_lambda
from ..control.controllers import PREDICTORS, smc_velocity_time_constant
from ..control.gains import Gains
from ..core.exceptions import InputError
from ..core.options import ControllerName, DesignMode
from ..core.progress import messages
from ..core.progress import progress as progress_bar
from ..hydraulics import NominalCylinder, ServoHydraulicCylinder
from ..model.nominal import NominalModel
from ..model.trajectory import LegReference, hold
from ..scenario.sections import DesignSection
from ..sim.loop_delay import NO_DELAY, LoopDelay
from ..sim.metrics import summarize, transient_metrics
from ..sim.plant_config import PlantConfig
from ..sim.sensors import SensorModel
from ..sim.simulate import ClosedLoop, RolloutResult
from .rollout_metrics import (
    actual_perturbation,
    first_trajectory,
    lead_coefficient,
    robustness_flag,
    saturation_fractions,
    settling_time,
    tracking_metrics,
    trajectory_metrics,
    true_direction,
    true_leg_velocity,
)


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
    delay : LoopDelay or None
        Replaces the plant's loop delay (:mod:`stewart_dyn.sim.loop_delay`); ``None``: the plant's.
    expansion_only : bool
        The controller's nominal model uses its expansion column in both directions.
    flow_switching : bool
        Simulation plant: the flow-switched variant of the cylinder (its velocity gain per
        direction, the holding force continuous: :meth:`~stewart_dyn.hydraulics.NominalCylinder.from_servo`
        with ``flow_switching=True``) instead of the default Eq. 26.
    valve_overlap : float or None
        Experiment plant: the valve's land overlap (fraction of the spool stroke) instead of
        the rig's (``0.0``: a zero-lapped valve); ``None``: the rig's.
    mode : str or None
        Design mode of :func:`~stewart_dyn.control.gains_from_lambda` (``"paper"``:
        Table 2); ``None``: the design's.
    nominal : NominalModel or None
        Replaces the plant's nominal model in the design (e.g. the analytic Eq. 25 split
        beside the identified one); ``None``: the one the evaluation is given.
    pair_reference : bool
        With a stale reading (placement ``"reading"``) the controller gets the reference of
        the reading's instant (:class:`~stewart_dyn.sim.simulate.ClosedLoop` ``pair_reference``;
        SMCSPO with ``predict`` predicts the present and keeps the current reference);
        metrics stay against the true reference. Without it a loop that drives a reading
        :math:`d` samples old to the current reference leads the motion by :math:`d`
        samples, an error of about :math:`\dot l_d\, d\, T`. No effect on other placements.
    predict : bool
        With a stale reading of one period, SMCSPO runs its observer's one-step predictor
        with the held input (:func:`~stewart_dyn.control.observers.observer_controller`).
        No effect on other placements or on SMC.
    gravity_feedforward : bool or None
        The valve command adds the reference's gravity holding force :math:`f_g/K_{SV}`
        (:attr:`~stewart_dyn.control.gains.Gains.gravity_ff`); ``None``: as a practitioner
        builds the controller (:meth:`feeds_gravity_forward`).
    deadband_compensation : bool or None
        The controller compensates the plant valve's dead band (inverse dead band of
        :mod:`stewart_dyn.control.deadband`, ``deadband_v`` the plant's
        :attr:`~stewart_dyn.sim.plant_config.PlantConfig.command_dead_band`: 0.3 V for the proportional
        rig's 3 % lap, 0 on the simulation plant); ``None`` (default): as a practitioner
        builds the controller for a lapped valve, compensated; ``False``: not.
    """

    controller: ControllerName
    beta: float = 1.0
    filtered_velocity: bool = False
    lambda_d: float | None = None
    sensor: SensorModel | None = None
    delay: LoopDelay | None = None
    expansion_only: bool = False
    flow_switching: bool = False
    valve_overlap: float | None = None
    mode: DesignMode | None = None
    nominal: NominalModel | None = field(default=None, compare=False)
    pair_reference: bool = True
    predict: bool = True
    gravity_feedforward: bool | None = None
    deadband_compensation: bool | None = None

    def feeds_gravity_forward(self, config: PlantConfig) -> bool:
        r"""Whether the run's valve command carries the gravity feed-forward on ``config``.

        By default (``gravity_feedforward=None``) the SMC does where the plant's cylinders
        are force sources, their rod force algebraic in the command (Eq. 23, the simulation
        plant): there the weight needs the command :math:`f_g/K_{SV}`, and Eq. 27 alone
        leaves the static error :math:`F/(M_{TL}\lambda_d^2)` (9.4 mm at 20 rad/s). A
        valve-driven cylinder (the experiment plant,
        :attr:`~stewart_dyn.sim.cylinders.CylinderModel.holds_load`) holds the weight with its
        chamber pressures at a centred spool: its holding command is (nearly) zero, the
        valve-cylinder integrates and removes the offset by itself, and :math:`f_g/K_{SV}`
        would drive the legs (measured: a +9.6 mm offset, 9.76 mm RMS instead of 0.51 mm).
        SMCSPO keeps the paper's Eq. 15, its SPO estimating the weight as perturbation.
        """
        if self.gravity_feedforward is None:
            return self.controller == "smc" and not config.cylinders.holds_load
        return self.gravity_feedforward

    def plant(self, config: PlantConfig) -> PlantConfig:
        """``config`` with this run's sensor, loop delay, cylinder and valve changes."""
        sensor = self.sensor if self.sensor is not None else config.sensor
        delay = self.delay if self.delay is not None else config.delay
        cylinder, hydraulics = config.cylinder, config.hydraulics
        if self.flow_switching:
            cylinder = NominalCylinder.from_servo(ServoHydraulicCylinder(), m_a=cylinder.m_a, c_a=cylinder.c_a,
                                                  flow_switching=True)
        if self.valve_overlap is not None:
            hydraulics = dataclasses.replace(hydraulics, valve_overlap=self.valve_overlap)
        return dataclasses.replace(config, sensor=sensor, delay=delay, cylinder=cylinder, hydraulics=hydraulics)

    def resolved(self, config: PlantConfig) -> "Run":
        """This run with its defaults on ``config`` made explicit (the gravity feed-forward of
        :meth:`feeds_gravity_forward`, the dead-band compensation): two runs whose resolved
        forms are equal (and share ``nominal``) run the same rollout on ``config``."""
        return dataclasses.replace(self, gravity_feedforward=self.feeds_gravity_forward(config),
                                   deadband_compensation=self.deadband_compensation is not False)

    def predicts(self, config: PlantConfig) -> bool:
        """Whether the run's controller predicts its stale reading on ``config`` (this run's
        plant): ``predict``, SMCSPO, a reading one period old."""
        return (self.predict and self.controller in PREDICTORS and config.delay.reading_samples == 1)

    def loop(self, platform, config: PlantConfig, gains: Gains) -> ClosedLoop:
        """The compiled closed loop of this run on ``config`` (this run's plant)."""
        controller = build_controller(self.controller, gains, predict=self.predicts(config))
        return ClosedLoop(platform, config, controller, block=1, pair_reference=self.pair_reference)


logger = logging.getLogger(__name__)

#: The label of the paper's SMC, Eq. 27 with the nominal model of Eq. 5 and no load term.
PAPER_SMC = "SMC (Eq. 27, no feed-forward)"
#: The tracking table's runs: label -> Run.
RUNS: dict[str, Run] = {
    "SMC": Run("smc"),
    "SMC filtered": Run("smc", filtered_velocity=True),
    PAPER_SMC: Run("smc", gravity_feedforward=False),
    "SMCSPO": Run("smcspo"),
    "SMCSPO beta=0": Run("smcspo", beta=0.0),
    "SMCSPO paper design": Run("smcspo", mode="paper"),
}
#: The loop delay as a stale sensor: the plant's one period in the reading instead of the
#: command (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`).
STALE_SENSOR = LoopDelay("reading", 1)
#: One period and a half of the command's delay: a computation delay of half a period on
#: top of the default (the command written when computed, half a period after the next tick).
LATE_COMMAND = LoopDelay("command", 1, 0.5)
#: Runs that isolate a cause, on both plants: no loop delay, a longer one, and the delay as a
#: stale sensor (paired and predicted; SMCSPO paired only; neither: the loops that drive the
#: stale reading to the current reference, the placement of earlier versions).
DIAGNOSTIC_RUNS: dict[str, Run] = {
    "SMC no delay": Run("smc", delay=NO_DELAY),
    "SMCSPO no delay": Run("smcspo", delay=NO_DELAY),
    "SMC filtered no delay": Run("smc", filtered_velocity=True, delay=NO_DELAY),
    "SMC delay 1.5 periods": Run("smc", delay=LATE_COMMAND),
    "SMC filtered delay 1.5 periods": Run("smc", filtered_velocity=True, delay=LATE_COMMAND),
    "SMCSPO delay 1.5 periods": Run("smcspo", delay=LATE_COMMAND),
    "SMC stale sensor": Run("smc", delay=STALE_SENSOR),
    "SMCSPO stale sensor": Run("smcspo", delay=STALE_SENSOR),
    "SMCSPO stale sensor, no predictor": Run("smcspo", delay=STALE_SENSOR, predict=False),
    "SMC stale sensor, unpaired": Run("smc", delay=STALE_SENSOR, pair_reference=False),
    "SMCSPO stale sensor, unpaired": Run("smcspo", delay=STALE_SENSOR, pair_reference=False, predict=False),
}
#: Experiment plant only (its sensor is noisy, its valve lapped, its cylinders hold the load):
#: an ideal sensor, the gravity feed-forward forced on (the SMC's default leaves it off there:
#: :meth:`Run.feeds_gravity_forward`), the expansion column only, the valve's dead band left
#: uncompensated (every other run compensates it, as a practitioner does), and a zero-lapped valve.
EXPERIMENT_RUNS: dict[str, Run] = {
    "SMC ideal sensor": Run("smc", sensor=SensorModel()),
    "SMCSPO ideal sensor": Run("smcspo", sensor=SensorModel()),
    "SMC gravity feed-forward": Run("smc", gravity_feedforward=True),
    "SMCSPO expansion only": Run("smcspo", expansion_only=True),
    "SMC without dead-band compensation": Run("smc", deadband_compensation=False),
    "SMCSPO without dead-band compensation": Run("smcspo", deadband_compensation=False),
    "SMC filtered without dead-band compensation": Run("smc", filtered_velocity=True, deadband_compensation=False),
    "SMC zero-lap valve": Run("smc", valve_overlap=0.0),
    "SMCSPO zero-lap valve": Run("smcspo", valve_overlap=0.0),
    "SMC filtered zero-lap valve": Run("smc", filtered_velocity=True, valve_overlap=0.0),
}
#: Simulation plant only: the flow-switched cylinder (a direction-dependent velocity gain)
#: instead of Eq. 26, the realistic alternative of the paper's linear cylinder.
SIMULATION_RUNS: dict[str, Run] = {
    "SMC flow-switched valve": Run("smc", flow_switching=True),
    "SMCSPO flow-switched valve": Run("smcspo", flow_switching=True),
    "SMC filtered flow-switched valve": Run("smc", filtered_velocity=True, flow_switching=True),
}
#: The runs of each plant beyond :data:`RUNS` and :data:`DIAGNOSTIC_RUNS`.
PLANT_RUNS: dict[str, dict[str, Run]] = {"simulation": SIMULATION_RUNS, "experiment": EXPERIMENT_RUNS}
#: The label of the second experiment rig (the high-bandwidth servo valve) in tables.
SERVO_RIG = "experiment, servo valve"
#: The second experiment rig, the high-bandwidth servo valve (designed on the analytic split:
#: its first-order P loop cannot be identified as Table 1 was): does the SMC chatter there?
SERVO_RIG_RUNS: dict[str, Run] = {
    "SMC": Run("smc"),
    "SMC filtered": Run("smc", filtered_velocity=True),
    "SMC ideal sensor": Run("smc", sensor=SensorModel()),
    "SMCSPO": Run("smcspo"),
    "SMCSPO stale sensor": Run("smcspo", delay=STALE_SENSOR),
}


@dataclass
class PlantEvaluation:
    """The runs of one plant: ``results[label]`` (the first seed's rollout), ``gains[label]``,
    ``metrics[label]`` (medians and 90 % intervals over the ``seeds`` noise seeds) and
    ``per_seed[label]`` (``(seeds,)`` arrays of every metric)."""

    plant: str
    gains: dict = field(default_factory=dict)
    results: dict[str, RolloutResult] = field(default_factory=dict)
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)
    per_seed: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    seeds: int = 1


#: Noise seeds of every evaluated run (trajectories of one batch, streams ``(1, k)``,
#: :meth:`~stewart_dyn.sim.simulate.ClosedLoop.run`); the tables give the median and the 90 %
#: interval over them (:func:`~stewart_dyn.sim.metrics.summarize`). 12, a multiple of the 4
#: SIMD lanes: 10 seeds leave two trajectories to the scalar code and cost as much.
EVALUATION_SEEDS = 12
#: The metrics reported with their 90 % interval over seeds (the others as medians).
SPREAD_METRICS = ("rms_error_mm", "peak_error_mm", "offset_mean_mm", "offset_worst_mm", "dynamic_rms_mm",
                  "input_total_variation_V")


def expansion_only(nominal: NominalModel) -> NominalModel:
    """``nominal`` with its expansion column used for both directions."""
    m_tl, c_tl, k_sv = (np.repeat(getattr(nominal, t)[:, :1], 2, axis=1) for t in ("m_tl", "c_tl", "k_sv"))
    return NominalModel(m_tl, c_tl, k_sv, source=f"{nominal.source}, expansion column only")


def run_gains(run: Run, design: DesignSection, nominal: NominalModel, dt: float, *,
              plant: PlantConfig | None = None) -> Gains:
    """The Eq. 18 gains of ``run`` (the design's ``lambda_d``, ``eps_o``, ``eps_s``) on the
    plant ``plant`` (its cylinders decide the default gravity feed-forward,
    :meth:`Run.feeds_gravity_forward`; ``None``: without it unless the run asks for it); a
    design that violates the robustness condition warns (:class:`RobustnessWarning`). With
    ``plant`` the command compensates its valves' dead band
    (:attr:`~stewart_dyn.sim.plant_config.PlantConfig.command_dead_band`, 0 V without a lap) unless
    ``run.deadband_compensation`` is ``False``."""
    lam = design.lambda_d if run.lambda_d is None else run.lambda_d
    tau_v = smc_velocity_time_constant(lam) if run.filtered_velocity else 0.0
    nominal = run.nominal if run.nominal is not None else nominal
    nom = expansion_only(nominal) if run.expansion_only else nominal
    mode = run.mode if run.mode is not None else design.mode
    gravity_ff = run.feeds_gravity_forward(plant) if plant is not None else bool(run.gravity_feedforward)
    gains = gains_from_lambda(lam, eps_o=design.eps_o, eps_s=design.eps_s, beta=run.beta, nominal=nom, dt=dt,
                              tau_v=tau_v, mode=mode, gravity_ff=gravity_ff)
    compensate = run.deadband_compensation is not False
    return gains.with_changes(deadband_v=run.plant(plant).command_dead_band) if compensate and plant else gains


def _seed_count(seeds: int) -> int:
    """``seeds`` as an int >= 1, else InputError naming the argument and the range."""
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)) or seeds < 1:
        raise InputError(f"evaluate_plant: seeds (noise seeds per run) must be an integer >= 1, got {seeds!r}")
    return int(seeds)


def evaluate_run(platform, config: PlantConfig, run: Run, gains: Gains, reference: LegReference, *,
                 seeds: int = EVALUATION_SEEDS, q0: np.ndarray | None = None, transient: bool = False
                 ) -> tuple[RolloutResult, dict[str, np.ndarray]]:
    """``run`` over ``seeds`` noise seeds in one batch: ``reference`` repeated ``seeds``
    times, trajectory ``k`` on noise stream ``(1, k)`` (stream 0 is the single-seed run of
    earlier versions). A sensor without noise makes the run deterministic: one trajectory
    (its spread is 0). Returns the first trajectory's result and the per-seed metrics
    (:func:`trajectory_metrics`, :func:`robustness_flag`, with ``transient`` also
    :func:`~stewart_dyn.sim.metrics.transient_metrics` of the whole run), ``(seeds,)`` or ``(1,)``."""
    plant = run.plant(config)
    seeds = _seed_count(seeds) if plant.sensor.noise_std > 0.0 else 1
    batch = LegReference.concatenate([reference] * seeds)
    result = run.loop(platform, plant, gains).run(batch, q0=q0, seed=1)
    per_seed = trajectory_metrics(result, gains)
    if transient:
        per_seed.update(transient_metrics(result.t, result.error))
    per_seed.update({k: np.full(seeds, v) for k, v in robustness_flag(run.controller, gains).items()})
    return first_trajectory(result, reference if reference.n_trajectories == 1 else None), per_seed


def evaluate_plant(platform, config: PlantConfig, nominal: NominalModel, design: DesignSection,
                   reference: LegReference, *, runs: dict[str, Run] | None = None,
                   q0: np.ndarray | None = None, progress=None, label: str | None = None,
                   seeds: int = EVALUATION_SEEDS, transient: bool = False) -> PlantEvaluation:
    """Run every entry of ``runs`` (default :data:`RUNS`) on ``config`` over ``seeds`` noise
    seeds (:func:`evaluate_run`), starting at the pose ``q0`` (default: on the reference).
    ``metrics[label]`` holds the medians over seeds and, for :data:`SPREAD_METRICS`, the
    90 % interval (``name_p05``, ``name_p95``; :func:`~stewart_dyn.sim.metrics.summarize`);
    ``per_seed[label]`` the per-seed values (one for a noise-free sensor);
    ``results[label]`` the first seed's rollout. A run equal to an earlier one on ``config``
    (:meth:`Run.resolved`, e.g. the paper's SMC without feed-forward where the SMC has none)
    reuses its rollout under its own label.
    One line per run to ``progress`` (a callable; default the module's logger,
    :func:`~stewart_dyn.core.progress.messages`) and a bar where the application enables bars
    (:mod:`stewart_dyn.core.progress`). ``label`` names the plant in tables (default ``config.kind``)."""
    out = PlantEvaluation(plant=config.kind if label is None else label, seeds=_seed_count(seeds))
    runs = RUNS if runs is None else runs
    log = messages(progress, logger)
    bar = progress_bar(runs.items(), total=len(runs), desc=f"{out.plant} runs", unit="run",
                       enabled=None)
    ran: dict[tuple, str] = {}        # a run equal to one before (another label) reuses its rollout
    for label, run in bar:
        same = ran.setdefault((run.resolved(config), id(run.nominal)), label)
        if same != label:
            result, gains, per_seed = out.results[same], out.gains[same], out.per_seed[same]
        else:
            gains = run_gains(run, design, nominal, config.control_dt, plant=config)
            result, per_seed = evaluate_run(platform, config, run, gains, reference, seeds=seeds, q0=q0,
                                            transient=transient)
        out.results[label], out.gains[label], out.per_seed[label] = result, gains, per_seed
        out.metrics[label] = m = seed_summary(per_seed)
        log(f"  {out.plant:10s} {label:22s} rms {m['rms_error_mm']:6.2f} mm [{m['rms_error_mm_p05']:.2f}, "
            f"{m['rms_error_mm_p95']:.2f}] over {len(per_seed['status'])} seeds, offset {m['offset_mean_mm']:5.2f} mm, dynamic "
            f"{m['dynamic_rms_mm']:5.2f} mm, peak {m['peak_error_mm']:6.2f} mm, input TV "
            f"{m['input_total_variation_V']:8.2f} V, {result.status_text()[0]}")
    return out


def seed_summary(per_seed: dict[str, np.ndarray]) -> dict[str, float]:
    """The table's entries of a run: medians over seeds of every metric, and the 90 %
    interval of :data:`SPREAD_METRICS` (:func:`~stewart_dyn.sim.metrics.summarize`)."""
    full = summarize(per_seed)
    return {k: v for k, v in full.items()
            if not k.endswith(("_p05", "_p95")) or k[:-4] in SPREAD_METRICS}


#: A start away from the reference (:func:`evaluate_offset_start`): where the saturations act.
OFFSET_RUNS: dict[str, Run] = {
    "SMC": Run("smc"),
    "SMC filtered": Run("smc", filtered_velocity=True),
    "SMCSPO": Run("smcspo"),
    "SMCSPO paper design": Run("smcspo", mode="paper"),
}


def evaluate_offset_start(platform, config: PlantConfig, nominal: NominalModel, design: DesignSection, *,
                          offset: float = -0.04, duration: float = 3.0, progress=None) -> PlantEvaluation:
    """:data:`OFFSET_RUNS` holding home after a start ``offset`` m in heave away from it
    (the platform released 40 mm low), so that the observer and controller errors start
    far outside their boundary layers; over :data:`EVALUATION_SEEDS` seeds, with the
    transient's metrics that exclude the initial offset (overshoot after the first zero
    crossing, peak after :data:`~stewart_dyn.sim.metrics.TRANSIENT_WINDOW`, settling time to
    1 mm; :func:`~stewart_dyn.sim.metrics.transient_metrics`)."""
    ref = hold(platform, np.arange(0.0, duration + 0.5 * config.control_dt, config.control_dt))
    q0 = platform.home_pose + np.array([0.0, 0.0, offset, 0.0, 0.0, 0.0])
    return evaluate_plant(platform, config, nominal, design, ref, runs=OFFSET_RUNS, q0=q0,
                          progress=progress, transient=True)


__all__ = ["Run", "RUNS", "PAPER_SMC", "OFFSET_RUNS", "EVALUATION_SEEDS", "SPREAD_METRICS", "evaluate_offset_start",
           "evaluate_run", "first_trajectory", "robustness_flag", "seed_summary", "settling_time",
           "lead_coefficient", "saturation_fractions", "trajectory_metrics", "DIAGNOSTIC_RUNS", "STALE_SENSOR",
           "EXPERIMENT_RUNS", "SIMULATION_RUNS", "PLANT_RUNS", "LATE_COMMAND",
           "SERVO_RIG", "SERVO_RIG_RUNS", "PlantEvaluation", "evaluate_plant", "tracking_metrics",
           "true_leg_velocity", "true_direction", "actual_perturbation", "expansion_only"]
