"""Single-cylinder closed loop (Eq. 26 + gravity, Coulomb friction, sinusoidal load):
SMC vs SMCSPO beta = 0 / 1 with the same step functions (Figs. 7-10 behaviours)."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control import gains_from_lambda
from stewart_dyn.control.plots import plot_runs
from stewart_dyn.control.single_cylinder import (CylinderPlant, SineReference,
                                                 compare_controllers, metrics, simulate)
from stewart_dyn.control.controllers import smcspo
from stewart_dyn.core.exceptions import SimulationError


def _runs(noise: float):
    plant = CylinderPlant(sensor_noise=noise)
    gains = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=plant.nominal())
    return compare_controllers(gains, plant, SineReference(), t_end=6.0)


@pytest.fixture(scope="module")
def runs():
    return _runs(0.0)


def test_smcspo_with_compensation_tracks_best(runs):
    m = {k: metrics(r) for k, r in runs.items()}
    print({k: {a: round(b, 5) for a, b in v.items()} for k, v in m.items()})
    best, beta0, smc = m["SMCSPO beta=1"], m["SMCSPO beta=0"], m["SMC"]
    assert best["rms_error"] < 0.5 * beta0["rms_error"]
    assert best["rms_error"] < 0.5 * smc["rms_error"]
    assert best["peak_error"] < min(beta0["peak_error"], smc["peak_error"])
    # the gravity load alone would leave Psi/lambda^2 = 24.5 mm in the SMC loop
    assert 0.015 < smc["rms_error"] < 0.04


def test_perturbation_estimate_follows_the_actual_perturbation(runs):
    r = runs["SMCSPO beta=1"]
    sel = r.t > 1.0
    err = r.diag["psi_hat"][sel, 0] - r.psi_actual[sel, 0]
    assert np.sqrt(np.mean(err ** 2)) < 0.15 * np.sqrt(np.mean(r.psi_actual[sel, 0] ** 2))
    assert np.abs(r.diag["x1_tilde"]).max() < 0.01   # stayed inside the observer layer


def test_noisy_position_makes_smc_chatter_not_smcspo(runs):
    """Measurement noise (50 um) goes through the SMC's backward difference; the SMCSPO's
    observer filters it (Figs. 9-10: SMCSPO has less control activity)."""
    quiet, noisy = runs, _runs(5e-5)
    tv = {k: metrics(r)["input_tv"] for k, r in noisy.items()}
    assert tv["SMCSPO beta=1"] < 0.7 * tv["SMC"]
    assert metrics(noisy["SMC"])["input_tv"] > 1.5 * metrics(quiet["SMC"])["input_tv"]


def test_run_plot_and_bad_run(tmp_path, runs):
    plot_runs(runs, path=tmp_path / "runs.png")
    assert (tmp_path / "runs.png").stat().st_size > 10_000
    plant = CylinderPlant()
    c = smcspo(gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0, nominal=plant.nominal()))
    with pytest.raises(SimulationError, match="t_end"):
        simulate(c, plant, SineReference(), t_end=0.0)
