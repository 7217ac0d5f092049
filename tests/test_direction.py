"""The direction of Eq. 23: one criterion (stewart_dyn.hydraulics.direction), used by the
flow-switched simulation cylinder, the controllers and identification, decided at the
controller instants."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from stewart_dyn.scenario import DesignSection
from stewart_dyn.control import build_controller, gains_from_lambda
from stewart_dyn.studies.evaluation import RUNS, run_gains, tracking_metrics, true_direction, true_leg_velocity
from stewart_dyn.hydraulics import NominalCylinder, ServoHydraulicCylinder
from stewart_dyn.hydraulics.direction import (DEFAULT_HYSTERESIS, EXPANSION, RETRACTION,
                                              initial_direction, motion_direction)
from stewart_dyn.identification.experiment import direction_fraction
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import hold, paper_roll_translation


def test_motion_direction_hysteresis_numpy_and_casadi_agree():
    v = np.array([3e-3, -3e-3, 1e-3, -1e-3, 0.0, 2.5e-3, -2.5e-3])
    for prev, expected in ((EXPANSION, [1, 0, 1, 1, 1, 1, 0]), (RETRACTION, [1, 0, 0, 0, 0, 1, 0])):
        got = motion_direction(np.full(v.size, prev), v)
        np.testing.assert_array_equal(got, expected)
        p, s = ca.SX.sym("p", v.size), ca.SX.sym("v", v.size)
        fun = ca.Function("d", [p, s], [motion_direction(p, s)])
        np.testing.assert_array_equal(np.asarray(fun(np.full(v.size, prev), v)).ravel(), expected)
    np.testing.assert_array_equal(initial_direction(np.array([-1e-9, 0.0, 1e-9])), [0, 1, 1])
    assert DEFAULT_HYSTERESIS == 2e-3


@pytest.fixture(scope="module")
def fig6_run(platform):
    """SMCSPO on the simulation plant (one-sample delay) with the flow-switched cylinder (the
    variant with a direction), 1 s hold + 4 s of the Fig. 6 motion."""
    cylinder = NominalCylinder.from_servo(ServoHydraulicCylinder(), flow_switching=True)
    config = dataclasses.replace(PlantConfig.for_evaluation("simulation"), cylinder=cylinder)
    nominal = linear_split(platform, build_symbolic_model(platform), config.cylinder).nominal
    design = DesignSection(lambda_d=20.0, eps_o=0.0135, eps_s=0.5, beta=1.0, mode="compensated")
    gains = run_gains(RUNS["SMCSPO"], design, nominal, config.control_dt)
    loop = ClosedLoop(platform, config, build_controller("smcspo", gains), block=1)
    return loop.run(paper_roll_translation(platform, duration=4.0, hold=1.0))


def test_default_simulation_plant_has_no_direction():
    """Eq. 26, the paper's simulation: no latch state in the default simulation plant."""
    config = PlantConfig.for_evaluation("simulation")
    assert config.n_cylinder_states == 0 and not config.cylinders.latches


def test_plant_direction_is_the_motion_at_each_controller_instant(fig6_run):
    """The recorded Eq. 23 direction sigma_k (held over [t_k, t_k+1)) is motion_direction of
    the true leg rate at t_k, sample after sample: the criterion, applied once per period."""
    sigma = fig6_run.x[0, :, 12:18]
    ld = true_leg_velocity(fig6_run)[0]
    np.testing.assert_array_equal(sigma, true_direction(ld))
    assert 0.3 < np.mean(sigma[fig6_run.reference.motion] == 0) < 0.7     # both directions occur


def test_controller_direction_is_the_same_criterion_on_its_estimate(fig6_run):
    """The controller's nominal column follows motion_direction of its x_hat2."""
    d = fig6_run.diag
    x2, sigma_hat = d["x2_hat"][0], d["sigma_hat"][0]
    expected = np.empty_like(sigma_hat)
    prev = sigma_hat[0]
    for k in range(len(x2)):
        prev = expected[k] = motion_direction(prev, x2[k])
    np.testing.assert_array_equal(sigma_hat, expected)
    # and it agrees with the plant's direction most of the time
    assert tracking_metrics(fig6_run)["direction_agreement"] > 0.85


def test_identification_checks_direction_by_the_same_criterion():
    fs = 100.0
    t = np.arange(0, 5, 1 / fs)
    ramp = 0.015 * t + 2e-4 * np.sin(2 * np.pi * 3 * t)          # moving out, wiggling
    assert direction_fraction(ramp, fs, "expansion") == 1.0
    assert direction_fraction(ramp, fs, "retraction") == 0.0
    back = np.where(t < 2.5, 0.015 * t, 0.015 * (5 - t))          # reverses half-way
    assert 0.45 < direction_fraction(back, fs, "expansion") < 0.55
    slow = 0.001 * t                                              # 1 mm/s: inside the band
    assert direction_fraction(slow, fs, "retraction") == 1.0     # never clearly reversed


def test_single_cylinder_plant_switches_with_the_motion():
    from stewart_dyn.control.single_cylinder import CylinderPlant, SineReference, simulate
    from stewart_dyn.model.nominal import NominalModel
    plant = CylinderPlant(gravity_force=0.0, coulomb_force=0.0, disturbance_amplitude=0.0)
    nominal = NominalModel.uniform(100.0, 2000.0, 3000.0, 2000.0)
    gains = gains_from_lambda(20.0, eps_o=0.01, eps_s=0.5, beta=1.0, nominal=nominal)
    res = simulate(build_controller("smcspo", gains), plant, SineReference(amplitude=0.02), 4.0)
    sigma = res.diag["sigma_hat"][:, 0]
    assert set(np.unique(sigma)) == {0.0, 1.0}
    # the rod rises then falls with the (1 - cos) reference: retraction follows expansion
    rising = res.r[:, 6] > 5e-3
    falling = res.r[:, 6] < -5e-3
    assert np.mean(sigma[rising] == 1) > 0.9 and np.mean(sigma[falling] == 0) > 0.9


@pytest.fixture(scope="module")
def experiment_loops(platform):
    """SMC and SMCSPO on the experiment plant (20 um noise, one-sample delay, loaded start) with
    a zero-lapped valve: these tests are about the controllers' direction signals, and the
    proportional rig's 3 % lap holds a leg still through a reversal (its true direction then
    changes late, whatever the controller sees)."""
    base = PlantConfig.experiment()
    config = dataclasses.replace(base, hydraulics=dataclasses.replace(base.hydraulics, valve_overlap=0.0))
    nominal = linear_split(platform, build_symbolic_model(platform), config.equivalent_cylinder).nominal
    design = DesignSection(lambda_d=20.0, eps_o=0.0135, eps_s=0.5, beta=1.0, mode="compensated")
    return {name: ClosedLoop(platform, config, build_controller(
                name, run_gains(RUNS[label], design, nominal, config.control_dt, plant=config)), block=1)
            for name, label in (("smc", "SMC"), ("smcspo", "SMCSPO"))}


def test_no_column_switch_at_rest_under_sensor_noise(platform, experiment_loops):
    """Holding home for 4 s with 20 um sensor noise: the raw difference of the readings is
    noisier than the 2 mm/s hysteresis (sqrt(2) 20 um / 10 ms = 2.83 mm/s), yet neither
    controller's nominal column switches: their direction signals (SMC: reference rate plus
    the 0.1 s low-passed rate error, 0.195 mm/s; SMCSPO: x2_hat) stay far inside the band."""
    rest = hold(platform, np.arange(0.0, 4.0 + 1e-9, 0.01))
    for name, loop in experiment_loops.items():
        res = loop.run(rest, seed=3)
        raw_rate = np.diff(res.y[0], axis=0) / 0.01
        assert 2.5e-3 < raw_rate.std() < 3.2e-3                    # the premise: noise above v_h
        sigma = res.diag["sigma_hat"][0]
        assert np.count_nonzero(np.diff(sigma, axis=0)) == 0, name
        signal = res.diag["direction_rate" if name == "smc" else "x2_hat"][0][50:]
        assert signal.std() < 0.15 * DEFAULT_HYSTERESIS, name


def test_direction_follows_a_reversing_motion_under_noise(platform, experiment_loops):
    """On the Fig. 6 motion (legs reversing, noise on) each controller's column follows the
    true direction of Eq. 23's criterion, and the SMC's is the criterion on its signal."""
    ref = paper_roll_translation(platform, duration=4.0, hold=1.0)
    for name, loop in experiment_loops.items():
        res = loop.run(ref, seed=1)
        m = ref.motion
        sigma_hat = res.diag["sigma_hat"][0]
        truth = true_direction(true_leg_velocity(res)[0])
        assert set(np.unique(sigma_hat[m])) == {0.0, 1.0}
        assert np.mean(sigma_hat[m] == truth[m]) > 0.97, name
        if name == "smc":
            rate, expected, prev = res.diag["direction_rate"][0], np.empty_like(sigma_hat), sigma_hat[0]
            for k in range(len(rate)):
                prev = expected[k] = motion_direction(prev, rate[k])
            np.testing.assert_array_equal(sigma_hat, expected)
