"""The stable lambda_d range of the sampled loop with the loop delay (issue 20, item 2):
stewart_dyn.control.stability against a time-domain run of the nonlinear sampled loop."""

from __future__ import annotations

import tomllib
from functools import lru_cache
from importlib import resources

import numpy as np
import pytest

from stewart_dyn.control import build_controller
from stewart_dyn.control.base import N_REFERENCE
from stewart_dyn.control.design import MAX_LAMBDA_DT
from stewart_dyn.control.sampled_response import loop_matrix
from stewart_dyn.control.stability import (BOUND_FRACTION, delayed_loop_matrix, design_gains,
                                           lambda_upper_bound, loop_radius, plot_limits,
                                           stable_lambda_limit)
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.model.nominal import NominalModel

#: The experiment plant's velocity-matched nominal model (d = 22.3 1/s).
EXPERIMENT = NominalModel.uniform(89.5, 2000, 90.9, 73.8)
DT = 0.01


@lru_cache(maxsize=None)
def _limit(name: str, mode: str, delay: float) -> float:
    return stable_lambda_limit(name, mode, EXPERIMENT, DT, delay, rtol=2e-3)


def _rates(v: np.ndarray, u: np.ndarray, m: float, c: float, k: float) -> tuple[np.ndarray, np.ndarray]:
    """Nominal leg (Eq. 26 without load): (dx/dt, dv/dt) = (v, (K_SV u - C_TL v)/M_TL)."""
    return v, (k * u - c * v) / m


def _time_domain_growth(lambda_d: float, name: str, mode: str, delay: int, n: int = 600,
                        substeps: int = 20) -> float:
    """max |x1| over the last 50 samples / initial offset: the nonlinear sampled controller
    (its ``step``, not a Jacobian) on the nominal leg integrated by RK4, the command acting
    ``delay`` whole periods after the reading it was computed from."""
    gains = design_gains(lambda_d, mode, EXPERIMENT, DT)
    ctrl = build_controller(name, gains)
    m, c, k = (float(getattr(EXPERIMENT, t)[0, 0]) for t in ("m_tl", "c_tl", "k_sv"))
    x0 = 1e-8
    x, v = np.full(6, x0), np.zeros(6)
    r = np.zeros(N_REFERENCE)
    xc = ctrl.initial_state(x, r)
    xc[-ctrl.n_direction_states:] = 1.0   # direction held at expansion, as in the linear analysis
    queue = [np.zeros(6)] * delay
    h = DT / substeps
    peaks = []
    for _ in range(n):
        xc, u, _ = ctrl.simulate_step(xc, x.copy(), r)
        queue.append(u)
        u_act = queue.pop(0)
        for _ in range(substeps):
            k1 = _rates(v, u_act, m, c, k)
            k2 = _rates(v + h / 2 * k1[1], u_act, m, c, k)
            k3 = _rates(v + h / 2 * k2[1], u_act, m, c, k)
            k4 = _rates(v + h * k3[1], u_act, m, c, k)
            x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v = v + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        peaks.append(np.abs(x).max())
    return max(peaks[-50:]) / x0


def test_no_delay_matrix_has_the_loop_matrix_eigenvalues():
    """A second construction: with D = 0 the augmented map's eigenvalues are those of
    sampled_response.loop_matrix (CasADi Jacobian of the whole loop) on leg 1."""
    g = design_gains(30.0, "compensated", EXPERIMENT, DT)
    for name in ("smc", "smcspo"):
        full = loop_matrix(g, name)[::6, ::6]
        ref = np.sort_complex(np.linalg.eigvals(full))
        ours = np.sort_complex(np.linalg.eigvals(delayed_loop_matrix(g, name, 0.0)))
        np.testing.assert_allclose(ours[np.abs(ours) > 1e-9], ref[np.abs(ref) > 1e-9], atol=1e-10)


@pytest.mark.parametrize("name, mode, delay", [("smc", "compensated", 0), ("smc", "compensated", 1),
                                               ("smcspo", "paper", 1), ("smcspo", "compensated", 1)])
def test_time_domain_run_converges_below_and_diverges_above_the_limit(name, mode, delay):
    lim = _limit(name, mode, float(delay))
    assert _time_domain_growth(0.9 * lim, name, mode, delay) < 1e-2
    assert _time_domain_growth(1.1 * lim, name, mode, delay) > 1e2


def test_limit_without_delay_matches_the_sampling_analysis():
    """lambda_d dt at the SMC's no-delay limit: the design docstring's 0.845 was measured
    with Table 2's nominal model; here an independent check on the radius itself."""
    lim = _limit("smc", "compensated", 0.0)
    assert loop_radius(0.999 * lim, "smc", "compensated", EXPERIMENT, DT) < 1.0
    assert loop_radius(1.002 * lim, "smc", "compensated", EXPERIMENT, DT) >= 1.0
    assert lim * DT > MAX_LAMBDA_DT


@pytest.mark.parametrize("name, mode", [("smc", "compensated"), ("smcspo", "paper"),
                                        ("smcspo", "compensated")])
def test_one_sample_of_delay_lowers_the_limit(name, mode):
    assert _limit(name, mode, 1.0) < 0.85 * _limit(name, mode, 0.0)
    assert _limit(name, mode, 2.0) < _limit(name, mode, 1.0)


def test_fractional_delay_lies_between_its_neighbours_for_smc():
    assert _limit("smc", "compensated", 1.0) < _limit("smc", "compensated", 0.5) < _limit("smc", "compensated", 0.0)


def test_ga_bound_of_the_packaged_scenario_is_inside_the_stable_range():
    """The GA of the packaged scenario searches [lambda_min, lambda_max] lowered to
    BOUND_FRACTION of the stable limit of the design it tunes, with the experiment plant's
    one-sample delay (tuning.runner.within_stable_range); lambda_max itself is the sampling rule."""
    from stewart_dyn.scenario.loader import load_scenario
    from stewart_dyn.tuning.runner import settings_from_scenario, within_stable_range
    text = resources.files("stewart_dyn").joinpath("data/paper.toml").read_text()
    tuning = tomllib.loads(text)["tuning"]
    bound = lambda_upper_bound(tuning["design_mode"], EXPERIMENT, DT, 1.0)
    expected = min(BOUND_FRACTION * _limit("smcspo", tuning["design_mode"], 1.0), MAX_LAMBDA_DT / DT)
    assert bound == pytest.approx(expected, rel=3e-3)
    assert tuning["lambda_max"] == pytest.approx(MAX_LAMBDA_DT / DT)
    settings = within_stable_range(settings_from_scenario(load_scenario()), EXPERIMENT)
    assert settings.lambda_d == (tuning["lambda_min"], pytest.approx(bound)) and bound < tuning["lambda_max"]


def test_default_ga_bounds_are_the_stable_bound_of_the_default_design():
    """TuningSettings' default upper bound: lambda_upper_bound of its default design on the
    Eq. 25 nominal model with one sample of delay."""
    from stewart_dyn.tuning import TuningSettings
    settings = TuningSettings()
    bound = lambda_upper_bound(settings.design_mode, EXPERIMENT, DT, 1.0)
    assert settings.lambda_d[1] == pytest.approx(bound, rel=3e-3)


def test_the_bound_is_below_the_sampling_rule_and_falls_with_the_delay():
    bounds = [lambda_upper_bound("paper", EXPERIMENT, DT, d) for d in (0.0, 1.0, 2.0)]
    assert bounds[0] == MAX_LAMBDA_DT / DT          # without delay the rule binds
    assert bounds[2] < bounds[1] < MAX_LAMBDA_DT / DT


def test_bad_arguments_are_named():
    g = design_gains(20.0, "paper", EXPERIMENT, DT)
    with pytest.raises(ConfigurationError, match="delay"):
        delayed_loop_matrix(g, "smc", -1.0)
    with pytest.raises(ConfigurationError, match="controller"):
        delayed_loop_matrix(g, "so", 0.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="lambda_low"):
        stable_lambda_limit("smc", "paper", EXPERIMENT, DT, 1.0, lambda_low=80.0)


def test_plot_limits_writes_the_figure(tmp_path):
    table = {"delay": np.array([0.0, 1.0]), "SMC": np.array([84.5, 44.6])}
    png = plot_limits(table, tmp_path / "fig")
    assert png.exists() and png.with_suffix(".svg").exists()
