"""The loop delay as a plant property (stewart_dyn.sim.loop_delay): where it sits in the rollout,
the computation delay's two segments, the stale reading's reference pairing, and the SPO's
one-step predictor against the no-delay observer."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.control import gains_from_lambda, smcspo
from stewart_dyn.control.base import N_REFERENCE, DiscreteController
from stewart_dyn.control.controllers import build_controller
from stewart_dyn.control.observers import sliding_perturbation_observer
from stewart_dyn.control.single_cylinder import CylinderPlant, SineReference, metrics, simulate
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.sim.integrators import PLANT_METHOD, rk_step
from stewart_dyn.sim.loop_delay import NO_DELAY, LoopDelay
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.trajectory import LegReference

DT = 0.01
N = 30


def probe(predicts: int = 0) -> DiscreteController:
    """Commands the reference's position column as volts (open loop) and records the reading
    it was given (``diag["reading"]``) and its reference (``diag["reference"]``)."""
    x, y, r, p = ca.SX.sym("x", 1), ca.SX.sym("y", 6), ca.SX.sym("r", N_REFERENCE), ca.SX.sym("p", 1)
    step = ca.Function("probe", [x, y, r, p], [x, r[:6], ca.vertcat(y, r[:6])])
    y0, r0, p0 = ca.SX.sym("y0", 6), ca.SX.sym("r0", N_REFERENCE), ca.SX.sym("p0", 1)
    init = ca.Function("probe_init", [y0, r0, p0], [ca.SX.zeros(1)])
    return DiscreteController(name="probe", step=step, init=init, dt=DT, params=np.zeros(1),
                              diag_names=("reading", "reference"), predicts=predicts)


@pytest.fixture(scope="module")
def commands(platform) -> LegReference:
    """Three trajectories of N samples whose 'positions' are valve commands (V): the hold
    command plus a 2 Hz sine, and the same one and two periods late (0 V first, as the queue)."""
    hold_v = platform.leg_space_dynamics(platform.home_pose, np.zeros(6))[2] / PlantConfig().cylinder.k_sv_expansion
    t = np.arange(N) * DT
    u = hold_v + 0.01 * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.linspace(1.0, -1.0, 6)
    late = [np.vstack([np.zeros((d, 6)), u[:-d]]) for d in (1, 2)]
    zero = np.zeros((3, N, 6))
    return LegReference(t, np.stack([u, *late]), zero, zero)


def rollout(platform, delay: LoopDelay, reference: LegReference, predicts: int = 0, pair: bool = False):
    config = PlantConfig.simulation(delay=delay)
    q0 = np.repeat(platform.home_pose[None], reference.n_trajectories, axis=0)
    res = ClosedLoop(platform, config, probe(predicts), chunk=N, lanes=1, pair_reference=pair).run(
        reference, q0=q0)
    assert res.status_text() == ["ok"] * reference.n_trajectories
    return res


@pytest.mark.parametrize("samples", [1, 2])
def test_the_command_acts_its_delay_after_its_instant(platform, commands, samples):
    """Command placement, d samples: the plant run equals the no-delay run of the command
    sequence shifted by d periods (0 V first), while the record keeps the command computed
    at each instant."""
    late = rollout(platform, LoopDelay("command", samples), commands)
    now = rollout(platform, NO_DELAY, commands)
    np.testing.assert_allclose(late.u[0], commands.position[0])                  # computed at k
    np.testing.assert_allclose(late.x[0], now.x[samples], rtol=0, atol=1e-12)   # applied at k + d
    assert np.abs(late.x[0] - now.x[0]).max() > 1e-4                              # the shift matters


def test_the_computation_delay_splits_the_period(platform, commands):
    """Command placement, no whole sample, half a period of computation: over [k, k+1) the
    plant gets u_{k-1} for 5 ms, then u_k; checked against an explicit two-segment step."""
    res = rollout(platform, LoopDelay("command", 0, 0.5), commands)
    config = PlantConfig.simulation()
    loop = ClosedLoop(platform, config, probe(), chunk=N, lanes=1)
    step = rk_step(loop.dynamics, 0.005, 1, PLANT_METHOD["simulation"])
    u, x = commands.position[0], res.x[0]           # x: the state at each instant, directions latched

    def two_segments(k: int, early: np.ndarray) -> np.ndarray:
        return np.asarray(step(step(x[k], early)[0], u[k])[0]).ravel()[:12]   # pose and rates

    for k in (1, 7, 20):
        np.testing.assert_allclose(two_segments(k, u[k - 1]), x[k + 1, :12], rtol=0, atol=1e-10)
    np.testing.assert_allclose(two_segments(0, np.zeros(6)), x[1, :12], rtol=0, atol=1e-10)
    one_segment = np.asarray(step(step(x[7], u[7])[0], u[7])[0]).ravel()[:12]
    assert np.abs(one_segment - x[8, :12]).max() > 1e-6


def test_the_stale_reading_and_its_pairing(platform, commands):
    """Reading placement: the controller gets the previous reading (today's stale sensor) and
    the command acts at once; with ``pair_reference`` it gets the reference of the reading's
    instant, unless it predicts the reading forward itself."""
    ref = commands
    stale = rollout(platform, LoopDelay("reading", 1), ref)
    now = rollout(platform, NO_DELAY, ref)
    np.testing.assert_allclose(stale.x, now.x, rtol=0, atol=1e-12)            # command not delayed
    np.testing.assert_array_equal(stale.diag["reading"][:, 1:], stale.y[:, :-1])
    np.testing.assert_array_equal(stale.diag["reading"][:, 0], stale.y[:, 0])
    np.testing.assert_array_equal(stale.diag["reference"], ref.position)
    paired = rollout(platform, LoopDelay("reading", 1), ref, pair=True)
    np.testing.assert_array_equal(paired.diag["reference"], ref.delayed(1).position)
    np.testing.assert_array_equal(paired.reference.position, ref.position)    # metrics: the true one
    predicted = rollout(platform, LoopDelay("reading", 1), ref, predicts=1, pair=True)
    np.testing.assert_array_equal(predicted.diag["reference"], ref.position)


@pytest.mark.parametrize("kw, pattern", [
    (dict(placement="late"), r"LoopDelay.placement must be one of \['none', 'command', 'reading'\], got 'late'"),
    (dict(samples=-1), r"LoopDelay.samples must be an integer in \[0, 4\], got -1"),
    (dict(samples=1.0), r"LoopDelay.samples must be an integer"),
    (dict(computation=-0.1), r"LoopDelay.computation must be a fraction of the control period in \[0, 1\)"),
    (dict(placement="none", computation=0.5), r"LoopDelay.computation = 0.5 needs a delay placement"),
])
def test_bad_delays_name_the_field(kw, pattern):
    with pytest.raises(ConfigurationError, match=pattern):
        LoopDelay(**kw)


def test_the_computation_delay_must_be_whole_plant_steps():
    with pytest.raises(ConfigurationError, match=r"multiple of the plant's integration step plant_dt \(0.005 s\)"):
        PlantConfig.simulation(delay=LoopDelay("command", 1, 0.3))
    assert PlantConfig.experiment(delay=LoopDelay("command", 1, 0.3)).computation_steps() == 3
    assert PlantConfig.simulation(delay=LoopDelay("reading", 1, 0.5)).computation_steps() == 1
    with pytest.raises(ConfigurationError, match="predict=True needs an observer-based controller"):
        build_controller("smc", linear_gains(), predict=True)


def test_delay_queues_and_texts():
    assert (LoopDelay().command_queue, LoopDelay().reading_queue, LoopDelay().loop_samples) == (1, 0, 1)
    assert (LoopDelay("command", 1, 0.5).command_queue, LoopDelay("reading", 2).reading_queue) == (2, 2)
    assert LoopDelay("reading", 2, 0.2).command_queue == 1 and LoopDelay("reading", 2).loop_samples == 2
    assert NO_DELAY.loop_samples == 0 and LoopDelay("none", 3).loop_samples == 0
    assert LoopDelay().describe() == "command, 1 sample" and NO_DELAY.describe() == "none"
    assert LoopDelay("reading", 2, 0.5).describe() == "reading, 2 samples + 0.5 T"


#: A nominal linear leg: no friction, no rounding, one spool constant, the plant's own nominal
#: model in the design; a 1 Hz, 50 mm sine at which one period of delay costs tracking.
LINEAR = CylinderPlant(coulomb_force=0.0, sensor_resolution=0.0, k_sv_retraction=3000.0,
                       gravity_force=0.0, disturbance_amplitude=0.0)
SINE = SineReference(amplitude=0.05, frequency=2 * np.pi)
STALE = LoopDelay("reading", 1)


def linear_gains():
    return gains_from_lambda(20.0, eps_o=0.0135, eps_s=0.27, beta=1.0, nominal=LINEAR.nominal(), dt=DT)


def test_the_predictor_recovers_the_no_delay_estimate():
    """Open loop (the SPO with its feed-forward command, the same plant trajectory): the
    predicted estimate from the stale reading equals the no-delay observer's at every instant."""
    gains = linear_gains()
    plant = CylinderPlant(sensor_resolution=0.0)                  # any plant: the estimate is exact
    now = simulate(sliding_perturbation_observer(gains), plant, SINE, 2.0)
    late = simulate(sliding_perturbation_observer(gains, predict=True), plant, SINE, 2.0, delay=STALE)
    np.testing.assert_array_equal(late.l, now.l)
    for name in ("x2_hat", "psi_hat", "ubar"):
        np.testing.assert_allclose(late.diag[name], now.diag[name], rtol=0, atol=1e-12)
    # the unpredicted observer on the stale reading runs one sample behind
    behind = simulate(sliding_perturbation_observer(gains), plant, SINE, 2.0, delay=STALE)
    assert np.abs(behind.diag["x2_hat"] - now.diag["x2_hat"]).max() > 1e-2


def test_the_predicted_stale_loop_lies_between_no_delay_and_unpredicted():
    """Closed loop, SMCSPO on the nominal linear leg: with the predictor the stale-reading
    loop tracks within 1 % of the no-delay loop, its estimate within 0.5 mm/s of the no-delay
    one; the stale loop without it (reference paired; unpaired) is 2.8x (6x) worse. The
    command-held loop is the paired stale loop (the same reading/reference pairs, the same
    plant input) but for its first period."""
    gains = linear_gains()
    runs = {"none": simulate(smcspo(gains), LINEAR, SINE, 4.0),
            "predicted": simulate(smcspo(gains, predict=True), LINEAR, SINE, 4.0, delay=STALE, pair_reference=True),
            "paired": simulate(smcspo(gains), LINEAR, SINE, 4.0, delay=STALE, pair_reference=True),
            "unpaired": simulate(smcspo(gains), LINEAR, SINE, 4.0, delay=STALE),
            "command": simulate(smcspo(gains), LINEAR, SINE, 4.0, delay=LoopDelay())}
    rms = {k: metrics(r, t_from=1.0)["rms_error"] for k, r in runs.items()}
    assert rms["none"] <= rms["predicted"] <= 1.01 * rms["none"]
    assert rms["paired"] > 2.5 * rms["predicted"] and rms["unpaired"] > 2 * rms["paired"]
    assert np.abs(runs["predicted"].diag["x2_hat"] - runs["none"].diag["x2_hat"]).max() < 5e-4
    # one law, the same reading/reference pairs: only the first period differs (0 V in flight)
    gap = np.abs(runs["command"].l - runs["paired"].l).max(axis=1)
    assert gap[1] > 1e-5 and gap[300:].max() < 1e-12


def test_evaluation_runs_pair_and_predict_under_a_stale_sensor(platform):
    """evaluation.Run under a stale sensor: SMC gets the reference of its reading's instant,
    SMCSPO predicts and keeps the current one; neither with the command placement."""
    from stewart_dyn.studies.evaluation import STALE_SENSOR, Run
    gains = linear_gains()
    for delay, run, predicts, lag in ((STALE_SENSOR, Run("smcspo"), 1, 0), (STALE_SENSOR, Run("smc"), 0, 1),
                                      (STALE_SENSOR, Run("smcspo", predict=False), 0, 1),
                                      (STALE_SENSOR, Run("smc", pair_reference=False), 0, 0),
                                      (LoopDelay(), Run("smcspo"), 0, 0)):
        loop = run.loop(platform, run.plant(PlantConfig.for_evaluation("simulation", delay)), gains)
        assert (loop.controller.predicts, loop.reference_delay) == (predicts, lag), (delay, run)
    assert Run("smcspo", delay=NO_DELAY).plant(PlantConfig.for_evaluation("simulation")).delay == NO_DELAY
