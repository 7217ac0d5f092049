"""The scenario loader, the SMC/SMCSPO evaluation and the reproduce pipeline."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stewart_dyn.config import load_scenario
from stewart_dyn.evaluation import actual_perturbation, evaluate_plant
from stewart_dyn.exceptions import ConfigurationError
from stewart_dyn.figures import fig7_simulation, metrics_table
from stewart_dyn.hydraulics import NominalCylinder
from stewart_dyn.plant import PlantConfig
from stewart_dyn.simulate import ClosedLoop
from stewart_dyn.split import linear_split
from stewart_dyn.symbolic import build_symbolic_model
from stewart_dyn.trajectory import paper_roll_translation


def test_default_scenario_is_the_paper():
    s = load_scenario()
    assert s.design.lambda_d == 20.0 and s.design.beta == 1.0


def test_scenario_override_and_errors(tmp_path):
    good = tmp_path / "s.toml"
    good.write_text("[design]\nlambda_d = 21\n")
    assert load_scenario(good).design.lambda_d == 21.0
    bad = tmp_path / "bad.toml"
    bad.write_text("[design]\nlambda = 21\n")
    with pytest.raises(ConfigurationError, match=r"bad.toml: unknown field design.lambda"):
        load_scenario(bad)
    bad.write_text("[design]\nbeta = 'one'\n")
    with pytest.raises(ConfigurationError, match=r"design.beta = 'one' must be float"):
        load_scenario(bad)
    bad.write_text("[gains]\nk = 1\n")
    with pytest.raises(ConfigurationError, match=r"unknown table \[gains\]"):
        load_scenario(bad)
    with pytest.raises(ConfigurationError, match="scenario file not found"):
        load_scenario(tmp_path / "none.toml")


@pytest.fixture(scope="module")
def evaluation(platform):
    sym = build_symbolic_model(platform)
    nominal = linear_split(platform, sym, NominalCylinder()).nominal
    scenario = load_scenario()
    ref = paper_roll_translation(platform, duration=3.0, hold=1.5)
    return evaluate_plant(platform, PlantConfig.for_evaluation("simulation", 1), nominal,
                          scenario.design, ref, progress=None)


def test_smcspo_beats_smc_on_the_simulation_plant(evaluation):
    m = evaluation.metrics
    assert all(v["status"] == 0 for v in m.values())
    assert m["SMCSPO"]["rms_error_mm"] < 0.5 * m["SMC"]["rms_error_mm"]
    assert m["SMCSPO"]["rms_error_mm"] < 0.5 * m["SMC filtered"]["rms_error_mm"]
    assert m["SMCSPO"]["rms_error_mm"] < m["SMCSPO beta=0"]["rms_error_mm"]


def test_the_hold_settles_and_is_not_scored(evaluation):
    """Protocol: the platform starts unloaded and sags while the SPO finds the weight; by the
    end of the hold it is settled, and the metrics cover the motion (t >= 0) only."""
    res = evaluation.results["SMCSPO"]
    e, t = np.abs(res.error[0]), res.t
    assert t[0] == pytest.approx(-1.5) and res.reference.hold_duration == pytest.approx(1.5)
    sag = e[t < 0].max()
    assert sag > 5e-3                                   # the start transient (gravity sag)
    # settling at the slowest Eq. 18 pole, -3.8 rad/s: below 3 % after 1.5 s (e^-5.7 = 0.3 %
    # for the packaged 3 s hold)
    assert e[(t > -0.3) & (t < 0)].max() < 0.03 * sag
    m = evaluation.metrics["SMCSPO"]
    motion = res.reference.motion
    assert m["rms_error_mm"] == pytest.approx(1e3 * np.sqrt(np.mean(res.error[0][motion] ** 2)))
    assert m["peak_error_mm"] < 1e3 * e[t < 0].max()


def test_smc_velocity_estimates(evaluation):
    """The SMC's two velocity estimates: raw backward difference and the 0.4/lambda_d filter."""
    raw, filt = evaluation.gains["SMC"], evaluation.gains["SMC filtered"]
    assert raw.tau_v == 0.0 and filt.tau_v == pytest.approx(0.4 / 20.0)
    assert evaluation.metrics["SMC filtered"]["status"] == 0


def test_perturbation_estimate_follows_the_actual_perturbation(evaluation):
    """Fig. 7(d) vs 7(e): over the motion the SPO estimate tracks Psi."""
    res, gains = evaluation.results["SMCSPO"], evaluation.gains["SMCSPO"]
    psi = actual_perturbation(res, gains.alpha3)
    late = res.reference.motion
    est = res.diag["psi_hat"][0][late]
    # gravity makes the mean perturbation about -4 m/s^2 per leg; the estimate finds it
    assert np.mean(psi[late]) == pytest.approx(np.mean(est), abs=0.3)
    assert np.corrcoef(psi[late].ravel(), est.ravel())[0, 1] > 0.6


def test_figures_and_table(evaluation, tmp_path):
    png = fig7_simulation(evaluation, tmp_path)
    assert png.exists() and png.with_suffix(".svg").exists()
    rows = metrics_table([evaluation])
    assert {r["controller"] for r in rows} == {"SMC", "SMC filtered", "SMCSPO", "SMCSPO beta=0", "SMCSPO paper design"}


def test_both_plants_start_alike(platform):
    """Protocol configs: unloaded start on both plants (the servo chambers balanced at zero
    rod force), the scenario's sample delay on both."""
    from stewart_dyn.control.leg_pd import leg_pd_controller
    from stewart_dyn.trajectory import hold
    for kind in ("simulation", "experiment"):
        cfg = PlantConfig.for_evaluation(kind, 1)
        assert cfg.sensor.delay_samples == 1 and not cfg.loaded_start
    cfg = PlantConfig.for_evaluation("experiment", 0)
    hyd = cfg.hydraulics
    x0 = ClosedLoop(platform, cfg, leg_pd_controller(1.0, 0.0)).initial_states(
        hold(platform, np.arange(0, 0.1, 0.01)), None)[0]
    p = x0[12:].reshape(6, 4)[:, 2:]
    force = p[:, 0] * hyd.piston_area - p[:, 1] * hyd.annulus_area
    np.testing.assert_allclose(force, 0.0, atol=1.0)


@pytest.mark.slow
def test_reproduce_writes_everything(tmp_path):
    from stewart_dyn.reproduce import run
    report = run(tmp_path, skip_tuning=True, log=None)
    text = report.read_text()
    for name in ("Table 1", "Table 2", "Fig. 3", "Fig. 4", "Fig. 6", "Fig. 7", "Fig. 8", "Fig. 9", "Fig. 10"):
        assert name in text
    assert (tmp_path / "identification.toml").exists()
    assert (tmp_path / "tables" / "tracking.csv").exists()


def test_a_start_away_from_home_exercises_the_sliding_terms(platform):
    """Released 40 mm low, the controllers' saturations act (|s^| >= eps_s) while the
    observer, which starts on the measurement, stays in its layer; every run settles."""
    from stewart_dyn.evaluation import evaluate_offset_start, settling_time
    sym = build_symbolic_model(platform)
    config = PlantConfig.for_evaluation("simulation", 1)
    nominal = linear_split(platform, sym, config.cylinder).nominal
    ev = evaluate_offset_start(platform, config, nominal, load_scenario().design, duration=2.0,
                               progress=None)
    for label in ("SMCSPO", "SMCSPO paper design"):
        m = ev.metrics[label]
        assert m["status"] == 0 and m["peak_error_mm"] > 30.0
        assert m["controller_saturated"] > 0.02 and m["observer_saturated"] == 0.0
        assert settling_time(ev.results[label]) < 1.5
    assert np.isnan(ev.metrics["SMC filtered"]["observer_saturated"])


def test_reference_delayed_shifts_every_signal(platform):
    ref = paper_roll_translation(platform, duration=1.0, hold=0.2)
    late = ref.delayed(1)
    for name in ("position", "velocity", "acceleration"):
        a, b = getattr(ref, name), getattr(late, name)
        np.testing.assert_array_equal(b[:, 1:], a[:, :-1])
        np.testing.assert_array_equal(b[:, 0], a[:, 0])
    assert ref.delayed(0) is ref
    with pytest.raises(Exception, match="integer >= 0"):
        ref.delayed(-1)


def test_the_sample_delay_makes_the_loop_lead_by_one_sample(platform):
    """Experiment plant, one-sample delay: SMCSPO drives the 10 ms old reading to the current
    reference, so the true error is the reference rate times one period (regression
    coefficient ~1); given the reference of the reading's instant the error shrinks by > 3x.
    The valve's lands are zero-lapped here, to isolate the delay: with the proportional rig's
    3 % lap the dead band adds an error that is no lead (aligned 0.52 mm against 0.80 mm)."""
    from stewart_dyn.evaluation import Run
    base = PlantConfig.for_evaluation("experiment", 1)
    config = dataclasses.replace(base, hydraulics=dataclasses.replace(base.hydraulics, valve_overlap=0.0))
    nominal = linear_split(platform, build_symbolic_model(platform), config.equivalent_cylinder).nominal
    ref = paper_roll_translation(platform, duration=4.0, hold=1.5)
    runs = {"plain": Run("smcspo"), "aligned": Run("smcspo", aligned_reference=True)}
    ev = evaluate_plant(platform, config, nominal, load_scenario().design, ref, runs=runs, progress=None)
    m = ref.motion
    e = ev.results["plain"].error[0][m]
    lead = ref.velocity[0][m] * config.control_dt
    assert (e * lead).sum() / (lead * lead).sum() == pytest.approx(1.0, abs=0.15)
    assert ev.metrics["aligned"]["rms_error_mm"] < ev.metrics["plain"]["rms_error_mm"] / 3.0
    assert ev.results["aligned"].reference is ref
