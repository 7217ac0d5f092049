"""Region of attraction of the saturated SPO and closed-loop poles against lambda_d
(issue 9, items 1-2): stewart_dyn.control.analysis."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

from stewart_dyn.control import gains_from_lambda
from stewart_dyn.control.analysis import (closed_loop_poles, linear_perturbation_limit,
                                          observer_run, plot_pole_sweep, pole_sweep,
                                          region_of_attraction)
from stewart_dyn.control.design import min_observer_layer, nominal_damping
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.model.nominal import NominalModel

LAM, EPS_O = 20.0, 0.0135
#: eps_s = 3 m/s meets K >= k1^2/eps_o for every design below (the SPO does not use it).
EPS_S = 3.0
NOMINALS = {"inertial": NominalModel.uniform(100, 1e-9, 3000, 3000),
            "damped": NominalModel.uniform(90, 2000, 91, 91)}
#: The experiment plant's velocity-matched nominal model (d = 22.3 1/s).
EXPERIMENT = NominalModel.uniform(89.5, 2000, 90.9, 73.8)
KINDS = ("position", "perturbation")
ROBUSTNESS = "ignore::stewart_dyn.control.gains.RobustnessWarning"  # eps_s = 0.5 m/s


@lru_cache(maxsize=None)
def _gains(nominal: str, mode: str):
    return gains_from_lambda(LAM, eps_o=EPS_O, eps_s=EPS_S, beta=1.0, nominal=NOMINALS[nominal], mode=mode)


@lru_cache(maxsize=None)
def _region(nominal: str, mode: str, kind: str, plant: str) -> float:
    return region_of_attraction(_gains(nominal, mode), kind, plant=plant)


def test_linear_limit_inverts_min_observer_layer():
    g = _gains("inertial", "paper")
    p_lin = linear_perturbation_limit(g)
    assert p_lin == pytest.approx(LAM ** 2 * EPS_O / (2 * math.exp(-2)))
    assert p_lin == pytest.approx(19.95, abs=0.01)
    assert min_observer_layer(p_lin, LAM) == pytest.approx(EPS_O)


@pytest.mark.parametrize("plant", ["integrator", "leg"])
@pytest.mark.parametrize("nominal", sorted(NOMINALS))
@pytest.mark.parametrize("mode", ["paper", "compensated"])
def test_linear_regime_converges(mode, nominal, plant):
    g = _gains(nominal, mode)
    for kind in KINDS:
        run = observer_run(g, kind, 0.5, plant=plant)
        assert run.converged, (kind, run)


def test_paper_observer_stays_in_layer_below_linear_limit():
    """P = 0.5 P_lin: the Eq. 18 observer peaks at about 0.5 eps_o (sampling adds 2 %)."""
    g = _gains("inertial", "paper")
    run = observer_run(g, "perturbation", 0.5)
    assert 0.5 <= run.x1_peak < 0.52
    assert run.psi_final == pytest.approx(0.5 * linear_perturbation_limit(g), rel=1e-6)


def test_paper_region_is_small():
    """Table 2 design (alpha1 = alpha2 = 0): recovers up to ~1.5 P_lin (eps_o at 66 % of the
    linear peak), ~15 eps_o; at 2 P_lin the observer diverges (section 9: 50 % fails)."""
    assert 1.3 < _region("inertial", "paper", "perturbation", "integrator") < 1.8
    assert 10.0 < _region("inertial", "paper", "position", "integrator") < 20.0
    g = _gains("inertial", "paper")
    run = observer_run(g, "perturbation", 2.0)
    assert not run.converged and run.x1_peak > 1e3
    assert abs(run.psi_final - run.psi_target) > run.psi_target


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("nominal, plant", [("inertial", "integrator"), ("inertial", "leg"),
                                            ("damped", "leg")])
def test_compensated_region_at_least_10x_paper(nominal, plant, kind):
    """With the plant the design assumes (the damped nominal needs the damping coupling of
    the leg) the linear terms alpha1, alpha2 make the SPO converge from every error tried."""
    paper = _region(nominal, "paper", kind, plant)
    compensated = _region(nominal, "compensated", kind, plant)
    assert compensated >= 10.0 * paper
    assert compensated == 1e4


@pytest.mark.parametrize("kind", KINDS)
def test_damped_design_without_coupling_is_no_better(kind):
    """The d = 22 1/s design on a plant without the coupling (x'' = P) has lightly damped
    observer poles: its region is no larger than the paper's."""
    paper = _region("damped", "paper", kind, "integrator")
    compensated = _region("damped", "compensated", kind, "integrator")
    assert 0.5 * paper < compensated < 1.1 * paper


def test_damping_coupling_enlarges_paper_region():
    """The d x~2 term acts as extra linear correction: the paper design recovers from
    much larger errors on the damped leg than on the double integrator."""
    assert _region("damped", "paper", "perturbation", "leg") > 5.0 * _region(
        "damped", "paper", "perturbation", "integrator")
    assert _region("damped", "paper", "position", "leg") > 20.0 * _region(
        "damped", "paper", "position", "integrator")


def test_paper_failure_is_divergence_only_without_coupling():
    """On x'' = P the paper design's limit does not move with t_end (it diverges); on the
    damped leg it grows with t_end: Psi^ ramps at its saturated rate lambda_d^3 eps_o
    (108 m/s^3) and recovers late, not never."""
    g = _gains("damped", "paper")
    assert region_of_attraction(g, "perturbation", t_end=30.0) == pytest.approx(
        _region("damped", "paper", "perturbation", "integrator"))
    assert region_of_attraction(g, "perturbation", t_end=30.0, plant="leg") > 1.5 * _region(
        "damped", "paper", "perturbation", "leg")
    run = observer_run(g, "perturbation", 50.0, plant="leg")
    # saturated all along: Psi^ at sample n reflects n - 1 = 999 held corrections
    assert run.psi_final == pytest.approx(LAM ** 3 * EPS_O * (10.0 - g.dt), rel=1e-6)


@pytest.mark.parametrize("nominal, mode, kind, plant", [
    ("inertial", "paper", "perturbation", "integrator"),
    ("inertial", "paper", "position", "integrator"),
    ("damped", "paper", "perturbation", "leg"),
    ("damped", "compensated", "perturbation", "integrator"),
    ("inertial", "compensated", "perturbation", "integrator"),
])
def test_bisection_is_consistent(nominal, mode, kind, plant):
    g, limit = _gains(nominal, mode), _region(nominal, mode, kind, plant)
    assert limit > 0.0
    for below in (limit, limit / 1.05, limit / 3.0):
        assert observer_run(g, kind, below, plant=plant).converged
    if limit < 1e4:
        assert not observer_run(g, kind, 2.0 * limit, plant=plant).converged
        assert not observer_run(g, kind, limit * 1.02, plant=plant).converged


def test_leg_steady_state_is_sampled_perturbation():
    """On the ramping leg the held C_TL x^2_k lets the SPO see P/(1 + d dt/2)."""
    g = _gains("damped", "compensated")
    run = observer_run(g, "perturbation", 0.5, plant="leg")
    p = 0.5 * linear_perturbation_limit(g)
    d = nominal_damping(g.nominal)
    assert run.psi_target == pytest.approx(p / (1 + d * g.dt / 2))
    assert run.psi_final == pytest.approx(run.psi_target, rel=1e-6)
    assert observer_run(g, "perturbation", 0.5).psi_target == pytest.approx(p)


def test_bad_arguments():
    g = _gains("inertial", "paper")
    with pytest.raises(ConfigurationError):
        observer_run(g, "velocity", 1.0)
    with pytest.raises(ConfigurationError):
        observer_run(g, "position", 1.0, plant="valve")


@pytest.mark.filterwarnings(ROBUSTNESS)
def test_closed_loop_poles_shape():
    g = gains_from_lambda(LAM, eps_o=EPS_O, eps_s=0.5, beta=1.0, nominal=EXPERIMENT, mode="compensated")
    s = closed_loop_poles(g)
    assert s.shape == (5,) and np.all(s.real < 0)
    assert np.all(np.diff(s.real) <= 0)
    assert closed_loop_poles(g, "smc").shape == (3,)  # the backward difference adds a zero
    rho = np.max(np.abs(np.exp(s * g.dt)))
    assert rho == pytest.approx(pole_sweep(EXPERIMENT, [LAM], "compensated")["spectral_radius"][0])


@pytest.mark.filterwarnings(ROBUSTNESS)
def test_paper_slow_pole():
    """Section 7: the paper's observer ignores d x~2 and has a slow pole at about -3.5 rad/s
    (continuous root of p^3 + (L1+d)p^2 + (L2+dL1)p + a3^2 L2, d = 22.3 1/s)."""
    sweep = pole_sweep(EXPERIMENT, [LAM], "paper")
    assert -5.0 <= sweep["slowest_real"][0] <= -3.0
    g = gains_from_lambda(LAM, eps_o=EPS_O, eps_s=0.5, beta=1.0, nominal=EXPERIMENT, mode="paper")
    l1, l2, d = g.k1 / g.eps_o, g.k2 / g.eps_o, nominal_damping(EXPERIMENT)
    slow = np.roots([1, l1 + d, l2 + d * l1, g.alpha3 ** 2 * l2]).real.max()
    assert sweep["slowest_real"][0] == pytest.approx(slow, abs=0.2)


@pytest.mark.filterwarnings(ROBUSTNESS)
def test_compensated_poles_faster_than_paper():
    """Measured: the compensated slowest pole is -9.2 rad/s at lambda_d = 20 (not -0.8
    lambda_d: the five-fold root is split by the sampling), 2.6 times the paper's; at
    every lambda_d in 10..40 it is faster and the spectral radius smaller."""
    lams = [10.0, 20.0, 30.0, 40.0]
    paper, comp = (pole_sweep(EXPERIMENT, lams, m) for m in ("paper", "compensated"))
    assert -11.0 <= comp["slowest_real"][1] <= -8.0
    assert comp["slowest_real"][1] < 2.0 * paper["slowest_real"][1]
    assert np.all(comp["slowest_real"] < 1.5 * paper["slowest_real"])
    assert np.all(comp["spectral_radius"] < paper["spectral_radius"])
    assert np.all(comp["slowest_real"] > -np.asarray(lams))


@pytest.mark.filterwarnings(ROBUSTNESS)
def test_compensated_split_is_a_sampling_effect():
    """As dt -> 0 the compensated slowest pole moves towards -lambda_d; the paper's slow
    pole stays (it is a root of the continuous design)."""
    slow = {}
    for mode in ("paper", "compensated"):
        for dt in (0.01, 0.001):
            g = gains_from_lambda(LAM, eps_o=EPS_O, eps_s=0.5, beta=1.0, nominal=EXPERIMENT, dt=dt, mode=mode)
            slow[mode, dt] = closed_loop_poles(g).real.max()
    assert slow["compensated", 0.001] < slow["compensated", 0.01] - 2.0
    assert slow["paper", 0.001] == pytest.approx(slow["paper", 0.01], abs=0.2)


@pytest.mark.filterwarnings(ROBUSTNESS)
def test_plot_pole_sweep(tmp_path):
    png = plot_pole_sweep(EXPERIMENT, np.linspace(8.0, 50.0, 8), tmp_path / "fig")
    assert png == tmp_path / "fig" / "poles_vs_lambda.png"
    for path in (png, png.with_suffix(".svg")):
        assert path.is_file() and path.stat().st_size > 1000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
