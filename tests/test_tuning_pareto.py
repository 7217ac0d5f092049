"""Two-objective tuning (issue 9, item 5): the objectives against a direct rollout, the
penalty of failed designs, the front's dominance properties, the GA's progress, the plot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stewart_dyn.control import RobustnessWarning
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.tuning.fitness import RolloutFitness
from stewart_dyn.tuning.pareto import (PENALTY, ParetoResult, evaluate_design, multi_objective,
                                       non_dominated, objectives_from_rollout, pareto_front,
                                       plot_pareto)
from stewart_dyn.tuning.settings import TuningSettings

#: 1 s of the Fig. 6 motion after 0.5 s of hold, on the simulation plant (noise-free).
SETTINGS = TuningSettings(plant="simulation", duration=1.0, hold=0.5, lambda_d=(8.0, 40.0),
                          eps_s=(0.1, 2.0))
pytestmark = pytest.mark.filterwarnings("ignore::stewart_dyn.control.RobustnessWarning")


@pytest.fixture(scope="module")
def fitness(platform) -> RolloutFitness:
    return RolloutFitness(SETTINGS, platform=platform)


@pytest.fixture(scope="module")
def lines() -> list[str]:
    return []


@pytest.fixture(scope="module")
def result(fitness, lines) -> ParetoResult:
    return pareto_front(SETTINGS, population=8, generations=3, seed=1, progress=lines.append,
                        fitness=fitness)


def dominates(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a <= b) and np.any(a < b))


# -- objectives ------------------------------------------------------------------------
def test_objectives_equal_a_direct_rollout(fitness):
    X = np.array([[20.0, 0.5], [35.0, 0.15], [9.0, 1.8]])
    F = multi_objective(fitness, X)
    # RMS (m) below 1 cm; input TV (V) below 10 V (about 4.4 V: with Eq. 26's K_SV = 90.9 N/V
    # the commands are 72 times those of the former stall-based 6546 N/V, same forces)
    assert F.shape == (3, 2) and np.all(np.isfinite(F)) and np.all((F > 0) & (F < [0.01, 10.0]))
    motion = fitness.reference.motion
    assert 0 < motion.sum() < len(motion)                     # the hold is there, and not scored
    for x, (rms, tv) in zip(X, F):
        params = fitness.gains(SETTINGS.decode(x)).param_vector()
        res = fitness.loop.run(fitness.reference, params=params[None], seed=SETTINGS.seed)
        assert res.status[0] == 0
        e = (res.l[0] - fitness.reference.position[0])[motion]
        u = res.u[0][motion]
        assert rms == pytest.approx(np.sqrt(np.sum(e ** 2) / e.size), rel=1e-10)
        per_leg = [sum(abs(u[k + 1, j] - u[k, j]) for k in range(len(u) - 1)) for j in range(6)]
        assert tv == pytest.approx(np.mean(per_leg), rel=1e-10)
    assert F[1, 0] < F[0, 0] < F[2, 0]                          # faster poles track better


def test_evaluate_design_is_an_individual(fitness):
    design = {"lambda_d": 20.0, "beta": 1.0, "eps_o": 0.0135, "eps_s": 0.5}
    assert evaluate_design(fitness, design) == tuple(multi_objective(fitness, [[20.0, 0.5]])[0])
    with pytest.raises(ConfigurationError, match="another value"):
        evaluate_design(fitness, {**design, "beta": 0.5})     # beta is fixed at 1
    with pytest.raises(ConfigurationError, match="missing"):
        evaluate_design(fitness, {"lambda_d": 20.0})


def test_invalid_gains_get_the_penalty(fitness):
    """lambda_d = 60 rad/s (outside the bounds, given directly): lambda_d dt = 0.6 > 0.5."""
    with pytest.raises(ConfigurationError):
        fitness.gains(SETTINGS.decode([60.0, 0.5]))
    F = multi_objective(fitness, [[60.0, 0.5], [20.0, 0.5]])
    assert F[0].tolist() == [PENALTY, PENALTY]
    assert F[1] == pytest.approx(multi_objective(fitness, [[20.0, 0.5]])[0], rel=1e-12)


def test_stopped_and_non_finite_runs_get_the_penalty():
    rng = np.random.default_rng(0)
    error, u = rng.normal(size=(4, 12, 6)), rng.normal(size=(4, 12, 6))
    motion = np.arange(12) >= 2
    error[2, 5, 1] = np.nan
    u[3, 7, 4] = np.inf
    F = objectives_from_rollout(error, u, motion, np.array([0, 1, 0, 0]))
    assert F[0] == pytest.approx([np.sqrt(np.mean(error[0, 2:] ** 2)),
                                  np.abs(np.diff(u[0, 2:], axis=0)).sum(axis=0).mean()])
    assert np.all(F[1:] == PENALTY)
    error[0, :2] = 1e6                                          # the hold does not count
    assert objectives_from_rollout(error, u, motion, np.zeros(4))[0] == pytest.approx(F[0])


def test_robustness_violations_are_reported_not_silenced(fitness):
    fresh = RolloutFitness(SETTINGS, platform=fitness.platform, loop=fitness.loop)
    with pytest.warns(RobustnessWarning, match="robustness condition"):
        multi_objective(fresh, [[20.0, 0.13]])


# -- the front -------------------------------------------------------------------------
def test_non_dominated_on_a_known_set():
    F = np.array([[1, 5], [2, 2], [3, 3], [5, 1], [2, 2], [0.5, PENALTY], [4, 1]], float)
    assert non_dominated(F).tolist() == [0, 1, 4, 6]            # sorted by the first objective


def test_front_is_non_dominated_and_evaluated(result):
    assert isinstance(result, ParetoResult) and result.names == ("lambda_d", "eps_s")
    assert len(result.X_all) == len(result.F_all) == len(result.generation) == 24
    assert set(result.generation.tolist()) == {1, 2, 3}
    lo, hi = SETTINGS.bounds
    assert np.all((result.X_all >= lo) & (result.X_all <= hi))
    assert len(result.F) >= 2 and np.all(np.diff(result.F[:, 0]) >= 0)
    for i, a in enumerate(result.F):
        assert not any(dominates(b, a) for b in result.F_all)   # nothing evaluated beats it
        assert not any(dominates(b, a) for j, b in enumerate(result.F) if j != i)
    for x, f in zip(result.X, result.F):                        # every front point was evaluated
        hit = np.flatnonzero(np.all(result.X_all == x, axis=1))
        assert len(hit) and np.all(result.F_all[hit[0]] == f)
    ok = result.F_all[result.F_all[:, 0] < PENALTY]
    for f in ok:                                                # and it covers every evaluated one
        assert any(np.all(g <= f) for g in result.F)
    np.testing.assert_array_equal(result.F.min(axis=0), ok.min(axis=0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.F = None


def test_ga_progresses_and_the_front_is_a_trade_off(result, lines):
    assert len(lines) == 3 and lines[-1].startswith("generation 3/3: 24 evaluated")
    # offspring of NSGA-II reach the front: later generations improve on the random start
    assert np.any(result.generation[[np.flatnonzero(np.all(result.X_all == x, axis=1))[0]
                                     for x in result.X]] > 1)
    # the two ends of the trade-off: the best tracking has the faster pole than the calmest input
    best_rms, calm = result.designs()[0], result.designs()[-1]
    assert best_rms["lambda_d"] > calm["lambda_d"] and result.F[0, 1] > result.F[-1, 1]


def test_pareto_front_refuses_a_fitness_of_other_settings(fitness):
    with pytest.raises(ConfigurationError, match="other settings"):
        pareto_front(SETTINGS.with_changes(eps_o=0.01), generations=1, fitness=fitness)


def test_plot_files(result, fitness, tmp_path):
    mark = evaluate_design(fitness, {"lambda_d": 20.0, "eps_s": 0.5})
    png = plot_pareto(result, tmp_path / "out", marks={"paper design": mark})
    assert png == tmp_path / "out" / "pareto_front.png"
    assert png.stat().st_size > 1000 and png.with_suffix(".svg").stat().st_size > 1000
    assert "paper design" in png.with_suffix(".svg").read_text()
