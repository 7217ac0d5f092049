"""GA tuning of lambda_d (Sec. 3.2, Eqs. 19-20): fitness, failures, GA progress, checkpoints
and resume, TOML settings and results, plot, command line, dask."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from stewart_dyn.core.outlock import LOCK_NAME

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.sim.loop_delay import LoopDelay
from stewart_dyn.model.trajectory import paper_roll_translation
from stewart_dyn.tuning import (CHECKPOINT_NAME, STATUS, DaskFitness, GenerationRecord, RolloutFitness,
                                TuningResult, TuningSettings, fitness_values, load_checkpoint, main,
                                run_tuning, sliding_error, split_population, write_outputs)

#: 2 s of the Fig. 6 reference, no hold, the paper's design (Table 2): on the simulation plant
#: f rises with lambda_d up to ~45 rad/s (a landscape for testing the GA's mechanics).
#: The GA machinery's test problem: the simulation plant without loop delay (the plant these
#: tests were written on; with the default one-period delay lambda_d = 45 rad/s lies beyond
#: the sampled loop's stability limit, S_e 796 instead of 20).
FAST = TuningSettings(duration=2.0, hold=0.0, population=8, generations=4, seed=3, design_mode="paper",
                      delay_placement="none")


def interior_optimum(X: np.ndarray) -> np.ndarray:
    """A known landscape without rollouts: f = 1/(1 + (lambda_d - 30)^2)."""
    return 1.0 / (1.0 + (X[:, 0] - 30.0) ** 2)


def comparable(result: TuningResult) -> list[dict]:
    """The history without the wall times (which differ between runs)."""
    return [{k: v for k, v in asdict(r).items() if k != "seconds"} for r in result.history]


@pytest.fixture(scope="module")
def rollout() -> RolloutFitness:
    return RolloutFitness(FAST)


@pytest.fixture(scope="module")
def straight(rollout, tmp_path_factory) -> TuningResult:
    """An uninterrupted 4-generation run on the rollout fitness."""
    return run_tuning(FAST, out_dir=tmp_path_factory.mktemp("straight"), fitness=rollout, progress=None)


# -- Eqs. 19-20 ----------------------------------------------------------------------
def test_sliding_error_and_fitness_follow_eqs_19_20():
    rng = np.random.default_rng(0)
    s_hat = rng.normal(size=(5, 30, 6))
    se = sliding_error(s_hat)
    np.testing.assert_allclose(se, [np.sum(np.abs(s_hat[k])) for k in range(5)])
    status = np.array([0, 1, 2, 0, 0])
    s_hat[3, 7, 2] = np.nan
    s_hat[4, 0, 0] = np.inf
    f = fitness_values(s_hat, status, weight=7.0)
    assert f[0] == pytest.approx(7.0 / (1.0 + se[0]), rel=1e-14)
    assert f[1:].tolist() == [0.0, 0.0, 0.0, 0.0]


def test_rollout_fitness_is_eq_20_and_batch_independent(rollout):
    ev = rollout.evaluate(np.array([[20.0], [45.0], [10.0]]))
    assert ev.status.tolist() == [0, 0, 0]
    np.testing.assert_allclose(ev.fitness, FAST.weight / (1.0 + ev.sliding_error), rtol=1e-14)
    assert ev.fitness[2] < ev.fitness[0] < ev.fitness[1]       # the landscape prefers larger lambda_d
    alone = rollout.evaluate(np.array([[45.0]]))
    assert alone.fitness[0] == pytest.approx(ev.fitness[1], rel=1e-12)


def test_sliding_error_covers_the_motion_only(platform):
    """Eq. 19 sums |s_hat| over the motion: the hold at home before it is not scored."""
    settings = TuningSettings(duration=1.0, hold=0.5, delay_samples=1)
    fitness = RolloutFitness(settings, platform=platform)
    assert fitness.config.delay == LoopDelay("command", 1) and fitness.reference.hold_duration == 0.5
    ev = fitness.evaluate(np.array([[20.0]]))
    params = fitness.gains(settings.decode([20.0])).param_vector()
    res = fitness.loop.run(fitness.reference, params=params[None], seed=settings.seed)
    motion = fitness.reference.motion
    assert motion.sum() == 101 and (~motion).sum() == 50
    assert ev.sliding_error[0] == pytest.approx(sliding_error(res.diag["s_hat"][:, motion])[0], rel=1e-12)
    assert ev.sliding_error[0] < sliding_error(res.diag["s_hat"])[0]


def test_failing_individuals_get_zero_fitness(rollout):
    settings = FAST.with_changes(beta=(0.0, 12.0), eps_o=(1e-4, 0.05))
    fit = RolloutFitness(settings, loop=rollout.loop)
    X = np.array([[20.0, 1.0, 0.0135],     # fine
                  [20.0, 10.0, 0.0135],    # over-compensation drives a leg past its stroke
                  [20.0, 1.0, 1e-4],       # observer layer too thin: stroke exceeded, small S_e
                  [60.0, 1.0, 0.0135],     # lambda_d dt = 0.6 > 0.5: gains rejected by Eq. 18 checks
                  [np.nan, 1.0, 0.0135]])
    ev = fit.evaluate(X)
    assert ev.status[0] == 0 and ev.fitness[0] > 0.0
    assert ev.status[1] in (1, 2) and ev.status[2] in (1, 2)
    assert STATUS[int(ev.status[3])] == "invalid gains" and STATUS[int(ev.status[4])] == "invalid gains"
    assert ev.fitness[1:].tolist() == [0.0] * 4
    # the frozen run's S_e alone would have ranked it high: the status check is what zeroes it
    assert np.isfinite(ev.sliding_error[2]) and 1.0 / (1.0 + ev.sliding_error[2]) > 0.1 * ev.fitness[0]


# -- the GA --------------------------------------------------------------------------
def test_ga_improves_on_the_rollout_landscape(rollout, straight):
    hist = straight.history
    assert [r.generation for r in hist] == [1, 2, 3, 4]
    best = [r.best_fitness for r in hist]
    assert all(b1 >= b0 for b0, b1 in zip(best, best[1:]))                 # elitist
    assert best[-1] > np.median(hist[0].f) and best[-1] >= max(hist[0].f)
    assert best[-1] > best[0]
    assert straight.best["lambda_d"] > 0.75 * FAST.lambda_d[1]            # towards the upper bound
    assert straight.best["beta"] == 1.0 and straight.best["eps_o"] == FAST.eps_o
    again = rollout.evaluate(np.array([[straight.best["lambda_d"]]]))
    assert again.fitness[0] == pytest.approx(straight.best_fitness, rel=1e-12)


def test_population_is_one_batch_per_generation_and_progress_lines():
    calls, lines = [], []

    def counted(X):
        calls.append(len(X))
        return interior_optimum(X)

    result = run_tuning(FAST.with_changes(generations=3), fitness=counted, progress=lines.append)
    assert calls[0] == FAST.population and len(calls) <= 3 and all(c <= FAST.population for c in calls)
    distinct = {tuple(x) for r in result.history for x in r.x}
    assert sum(calls) == len(distinct)                  # each distinct design simulated once
    assert len(lines) == 4 and lines[2].startswith("generation 3/3: best lambda_d = ")
    assert lines[3].startswith(f"{len(distinct)} distinct designs of {3 * FAST.population} proposals")


def test_ga_finds_an_interior_optimum():
    result = run_tuning(FAST.with_changes(generations=15, population=10), fitness=interior_optimum,
                        progress=None)
    assert abs(result.best["lambda_d"] - 30.0) < 0.5
    assert result.best_fitness == pytest.approx(interior_optimum(np.array([[result.best["lambda_d"]]]))[0])


# -- checkpoints and resume ----------------------------------------------------------
def failing_in_generation(fitness, generation: int, error: BaseException):
    """``fitness`` that raises ``error`` at its ``generation``-th call (one call per generation)."""
    calls = []

    def fails(X):
        calls.append(1)
        if len(calls) == generation:
            raise error
        return fitness(X)

    return fails


def test_resume_after_a_kill_gives_the_uninterrupted_result(rollout, straight, tmp_path):
    dies_in_generation_3 = failing_in_generation(rollout, 3, KeyboardInterrupt("killed"))
    dies_in_generation_3.fingerprint = rollout.fingerprint       # the same fitness, as a resumed run checks
    with pytest.raises(KeyboardInterrupt):
        run_tuning(FAST, out_dir=tmp_path, fitness=dies_in_generation_3, progress=None)
    assert len(load_checkpoint(tmp_path / CHECKPOINT_NAME)["history"]) == 2
    left = [p.name for p in tmp_path.iterdir() if p.name != LOCK_NAME]        # the folder's lock file stays
    assert left == [CHECKPOINT_NAME]                                          # no temporary left over
    lines = []
    resumed = run_tuning(FAST, out_dir=tmp_path, resume=True, fitness=rollout, progress=lines.append)
    assert lines[0].startswith("resumed from") and len(lines) == 4
    assert "16 simulated in this run" in lines[-1]                            # the 2 resumed generations
    assert resumed.best == straight.best and resumed.best_fitness == straight.best_fitness
    assert comparable(resumed) == comparable(straight)
    other = RolloutFitness(FAST, loop=rollout.loop, reference=paper_roll_translation(rollout.platform, 1.5))
    with pytest.raises(ConfigurationError, match="another fitness"):
        run_tuning(FAST.with_changes(generations=5), out_dir=tmp_path, resume=True, fitness=other)


def test_resume_extends_a_finished_run_and_checks_settings(tmp_path):
    full = run_tuning(FAST.with_changes(generations=6), fitness=interior_optimum, progress=None)
    short = FAST.with_changes(generations=3, checkpoint=str(tmp_path / "ga.pkl"))
    run_tuning(short, fitness=interior_optimum, progress=None)
    longer = run_tuning(short.with_changes(generations=6), resume=True, fitness=interior_optimum,
                        progress=None)
    assert comparable(longer) == comparable(full)
    with pytest.raises(ConfigurationError, match=r"other settings: population = 8 \(now 10\)"):
        run_tuning(short.with_changes(population=10), resume=True, fitness=interior_optimum)
    with pytest.raises(ConfigurationError, match="already holds 6 generations"):
        run_tuning(short.with_changes(generations=4), resume=True, fitness=interior_optimum)
    (tmp_path / "bad.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ConfigurationError, match="cannot read tuning checkpoint"):
        run_tuning(short.with_changes(checkpoint=str(tmp_path / "bad.pkl")), resume=True,
                   fitness=interior_optimum)
    with pytest.raises(ConfigurationError, match="resume needs a checkpoint"):
        run_tuning(FAST, resume=True, fitness=interior_optimum)


# -- settings TOML -------------------------------------------------------------------
def test_settings_toml_round_trip_and_relative_paths(tmp_path):
    s = TuningSettings(lambda_d=(8.0, 40.0), beta=(0.5, 1.5), eps_s=0.7, population=12, weight=100.0,
                       plant="experiment", scheduler="tcp://127.0.0.1:8786")
    assert s.free_variables == ("lambda_d", "beta")
    assert s.decode([12.0, 0.9]) == {"lambda_d": 12.0, "beta": 0.9, "eps_o": 0.0135, "eps_s": 0.7}
    path = s.to_toml(tmp_path / "t.toml")
    assert TuningSettings.from_toml(path) == s
    (tmp_path / "rel.toml").write_text('[tuning]\nidentification = "id/identification.toml"\n'
                                       'checkpoint = "ck.pkl"\nlambda_d = [5, 45]\n')
    rel = TuningSettings.from_toml(tmp_path / "rel.toml")
    assert rel.identification == str(tmp_path / "id" / "identification.toml")
    assert rel.checkpoint == str(tmp_path / "ck.pkl") and rel.lambda_d == (5.0, 45.0)


@pytest.mark.parametrize("body, pattern", [
    ("lambda_d = [5.0, 60.0]",
     r"field 'lambda_d' = \(5.0, 60.0\) lies outside the allowed range \(0, 50\] rad/s"),
    ("lambda_d = [30.0, 20.0]", r"'lambda_d'.*lo < hi"),
    ("lambda_d = 20.0", r"'lambda_d' = 20.0 must be bounds"),
    ("lambda_d = [1, 2, 3]", r"'lambda_d'.*pair"),
    ("eps_o = 0.0", r"'eps_o' = 0.0 lies outside the allowed range \(0, inf\] m"),
    ("beta = [-1.0, 1.0]", r"'beta'.*\[0, inf\]"),
    ("population = 1", r"'population' = 1 must be an integer >= 2"),
    ("generations = 2.5", r"'generations' = 2.5 must be an integer >= 1"),
    ("weight = -1.0", r"'weight' = -1.0 lies outside the allowed range \(0, inf\]"),
    ("duration = 1000.0", r"'duration' = 1000.0 lies outside the allowed range \(0, 600\]"),
    ("eps_s = true", r"'eps_s' = True must be a finite number"),
    ("plant = 'real'", r"'plant' = 'real'; allowed: \['simulation', 'experiment'\]"),
    ("lambda = [5.0, 45.0]", r"unknown field\(s\) \['lambda'\]; allowed: \['lambda_d'"),
    ("scheduler = ''", r"'scheduler' = '' must be a non-empty string"),
    ("hold = -1.0", r"'hold' = -1.0 lies outside the allowed range \[0, 600\] s"),
    ("delay_samples = 5", r"'delay_samples' = 5 must be an integer in \[0, 4\]"),
])
def test_settings_toml_errors_name_file_field_value_range(tmp_path, body, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(f"[tuning]\n{body}\n")
    with pytest.raises(ConfigurationError, match=pattern) as info:
        TuningSettings.from_toml(path)
    assert str(path) in str(info.value)


def test_settings_file_errors(tmp_path):
    with pytest.raises(ConfigurationError, match="cannot read tuning settings"):
        TuningSettings.from_toml(tmp_path / "missing.toml")
    (tmp_path / "syntax.toml").write_text("[tuning\n")
    with pytest.raises(ConfigurationError, match="not valid TOML"):
        TuningSettings.from_toml(tmp_path / "syntax.toml")
    (tmp_path / "other.toml").write_text("[design]\nlambda_d = 20.0\n")
    with pytest.raises(ConfigurationError, match=r"no \[tuning\] table \(tables: \['design'\]\)"):
        TuningSettings.from_toml(tmp_path / "other.toml")


# -- result, plot, command line ------------------------------------------------------
def test_result_toml_and_plot(tmp_path):
    result = run_tuning(FAST.with_changes(generations=3), fitness=interior_optimum, progress=None)
    paths = write_outputs(result, tmp_path)
    assert paths["png"].stat().st_size > 10_000 and paths["svg"].stat().st_size > 10_000
    back = TuningResult.from_toml(paths["toml"])
    assert back == result and isinstance(back.history[0], GenerationRecord)
    assert back.best_sliding_error == pytest.approx(1.0 / result.best_fitness - 1.0)
    assert TuningSettings.from_toml(paths["toml"]) == result.settings     # the file is also a config


def test_main_runs_resumes_and_reports_errors(tmp_path, capsys):
    cfg = tmp_path / "cfg.toml"
    FAST.with_changes(generations=3).to_toml(cfg)
    out = tmp_path / "out"
    assert main(["--config", str(cfg), "--out", str(out), "--generations", "1", "--population", "8"]) == 0
    assert main(["--config", str(cfg), "--out", str(out), "--generations", "2", "--resume"]) == 0
    text = capsys.readouterr().out
    assert "generation 1/1" in text and "resumed from" in text and "generation 2/2" in text
    result = TuningResult.from_toml(out / "tuning.toml")
    assert len(result.history) == 2 and (out / "tuning_convergence.svg").exists()
    with pytest.raises(SystemExit) as refused:           # the typed option: refused by argparse
        main(["--config", str(cfg), "--out", str(out), "--population", "1"])
    assert refused.value.code == 2
    assert "--population = 1 lies outside the allowed range" in capsys.readouterr().err


# -- dask ----------------------------------------------------------------------------
def test_split_population():
    assert split_population(20, 2) == [slice(0, 16), slice(16, 20)]
    assert split_population(8, 3) == [slice(0, 8)]
    assert split_population(24, 3) == [slice(0, 8), slice(8, 16), slice(16, 24)]
    assert split_population(5, 1) == [slice(0, 5)]


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="dask.distributed not installed")
def test_dask_cluster_evaluates_like_the_local_batch(rollout):
    from distributed import LocalCluster
    X = np.linspace(6.0, 44.0, 10)[:, None]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = DaskFitness(FAST, cluster.scheduler_address)
        try:
            ev = remote.evaluate(X)
        finally:
            remote.close()
    local = rollout.evaluate(X)
    np.testing.assert_allclose(ev.fitness, local.fitness, rtol=1e-12)
    assert ev.status.tolist() == local.status.tolist()


def test_unreachable_scheduler_is_a_configuration_error():
    if importlib.util.find_spec("distributed") is None:
        with pytest.raises(ConfigurationError, match="needs dask.distributed"):
            DaskFitness(FAST, "tcp://127.0.0.1:9", timeout=1.0)
        return
    with pytest.raises(ConfigurationError, match="cannot reach the dask scheduler"):
        DaskFitness(FAST, "tcp://127.0.0.1:9", timeout=1.0)


# -- a real kill (slow) --------------------------------------------------------------
@pytest.mark.slow
def test_sigkill_and_resume_from_the_command_line(tmp_path):
    # long enough (12 generations of 4 s runs) that the kill after two recorded generations lands
    # mid-run: FAST's 4 generations of 2 s can finish between the poll and the kill
    settings = FAST.with_changes(generations=12, duration=4.0)
    straight = run_tuning(settings, out_dir=tmp_path / "straight", progress=None)
    cfg = tmp_path / "cfg.toml"
    settings.to_toml(cfg)
    code = "import sys; from stewart_dyn.tuning import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "--config", str(cfg), "--out", str(tmp_path)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = tmp_path / CHECKPOINT_NAME
    deadline = time.monotonic() + 300
    while not (ckpt.exists() and len(load_checkpoint(ckpt)["history"]) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(load_checkpoint(ckpt)["history"]) < settings.generations
    assert subprocess.run(argv + ["--resume"], capture_output=True).returncode == 0
    resumed = TuningResult.from_toml(Path(tmp_path) / "tuning.toml")
    assert resumed.best == straight.best and comparable(resumed) == comparable(straight)


def test_reproduce_stage_resumes_compatible_checkpoints_only(rollout, tmp_path):
    from stewart_dyn.scenario.loader import load_scenario
    from stewart_dyn.control.stability import lambda_upper_bound
    from stewart_dyn.tuning import reproduce_stage
    scenario = load_scenario().with_changes("tuning", generations=1, population=8)
    lines = []
    short = paper_roll_translation(rollout.platform, duration=1.0)
    args = (rollout.platform, rollout.nominal, scenario, short, tmp_path)
    first = reproduce_stage(*args, log=lines.append)
    # the upper bound: the scenario's, lowered to 0.75 of the tuned design's stable limit with
    # the loop delay (within_stable_range)
    bound = lambda_upper_bound(first.settings.design_mode, rollout.nominal, 0.01, 1.0)
    assert first.settings.lambda_d == (scenario.tuning.lambda_min, min(scenario.tuning.lambda_max, bound))
    assert bound < scenario.tuning.lambda_max and any("stable limit" in x for x in lines)
    assert first.settings.eps_o == scenario.design.eps_o and (tmp_path / "tuning.toml").exists()
    scenario = scenario.with_changes("tuning", generations=2)
    args = (rollout.platform, rollout.nominal, scenario, short, tmp_path)
    second = reproduce_stage(*args, log=lines.append)
    assert second.history[0] == first.history[0] and any(x.startswith("resumed from") for x in lines)
    scenario = scenario.with_changes("tuning", lambda_max=30.0)
    args = (rollout.platform, rollout.nominal, scenario, short, tmp_path)
    third = reproduce_stage(*args, log=lines.append)
    assert any("starting afresh" in x for x in lines[-4:]) and third.best["lambda_d"] <= 30.0


def test_true_error_objective_and_scipy_optimum(platform):
    """The 'tracking' objective sums |e' + 20 e| of the true leg error over the motion; scipy's
    bounded minimizer on the same fitness lands inside the bounds."""
    from stewart_dyn.studies.evaluation import true_leg_velocity
    from stewart_dyn.tuning.landscape import scipy_optimum
    settings = TuningSettings(duration=1.0, hold=0.5, objective="tracking", lambda_d=(10.0, 30.0))
    fitness = RolloutFitness(settings, platform=platform)
    ev = fitness.evaluate(np.array([[20.0]]))
    params = fitness.gains(settings.decode([20.0])).param_vector()
    res = fitness.loop.run(fitness.reference, params=params[None], seed=settings.seed)
    m = fitness.reference.motion
    s = (true_leg_velocity(res) - res.reference.velocity + 20.0 * res.error)[:, m]
    assert ev.sliding_error[0] == pytest.approx(np.abs(s).sum(), rel=1e-9)
    lam, f, n = scipy_optimum(settings.with_changes(objective="sliding"), (10.0, 30.0), platform=platform,
                              nominal=fitness.nominal, reference=fitness.reference, xatol=0.5)
    assert 10.0 <= lam <= 30.0 and f > 0 and n >= 3


def test_paper_scale_option(monkeypatch, tmp_path):
    """`stewart-dyn tune --paper` asks for the paper's 500 generations (here intercepted)."""
    import stewart_dyn.tuning.runner as tuning
    seen = {}

    def fake_run(settings, **kw):
        seen["settings"] = settings
        raise tuning.ConfigurationError("stop here")
    monkeypatch.setattr(tuning, "run_tuning", fake_run)
    assert main(["--paper", "--out", str(tmp_path)]) == 2
    assert seen["settings"].generations == 500 and seen["settings"].population == 40


@pytest.mark.parametrize("address, pattern", [
    ("not a url", "must be scheme://host:port"), ("http://host:8786", "scheme 'http'"),
    ("tcp://host", "needs a host and a port"), ("tcp://host:99999", "needs a host and a port"),
    (8786, "must be scheme://host:port"),
])
def test_scheduler_address_is_checked_before_connecting(address, pattern):
    from stewart_dyn.tuning.fitness import scheduler_address
    with pytest.raises(ConfigurationError, match=pattern):
        scheduler_address(address)
    assert scheduler_address("tls://10.0.0.5:8786") == "tls://10.0.0.5:8786"


def test_a_population_that_cannot_fit_is_refused_before_the_ga(platform, monkeypatch):
    from stewart_dyn.sim import simulate
    from stewart_dyn.core.exceptions import InputError
    monkeypatch.setattr(simulate, "available_memory", lambda: 10**6)     # 1 MB free
    with pytest.raises(InputError, match=r"a GA population of 200000 .* needs .* GiB"):
        RolloutFitness(FAST.with_changes(population=200000), platform=platform)


def test_checkpoint_writes_keep_their_share_of_the_time_and_always_the_end(tmp_path, monkeypatch):
    from stewart_dyn.tuning import runner

    writes = []
    real = runner.save_checkpoint
    monkeypatch.setattr(runner, "save_checkpoint", lambda path, state: writes.append(len(state["history"]))
                        or real(path, state))
    settings = FAST.with_changes(generations=6)
    monkeypatch.setattr(runner, "CHECKPOINT_SHARE", 1e-12)
    run_tuning(settings, out_dir=tmp_path / "a", fitness=interior_optimum, progress=None)
    assert writes == [1, 6]                                 # the first and the last generation
    monkeypatch.setattr(runner, "CHECKPOINT_SHARE", 1.0)
    writes.clear()
    run_tuning(settings, out_dir=tmp_path / "b", fitness=interior_optimum, progress=None)
    assert writes == [1, 2, 3, 4, 5, 6]                     # every generation when writes may take it all
    monkeypatch.setattr(runner, "CHECKPOINT_SHARE", 1e-12)
    writes.clear()
    fails_in_generation_4 = failing_in_generation(interior_optimum, 4, RuntimeError("worker lost"))
    with pytest.raises(RuntimeError, match="worker lost"):
        run_tuning(settings, out_dir=tmp_path / "c", fitness=fails_in_generation_4, progress=None)
    assert writes == [1, 3]                                 # the finished generations are kept
    assert len(load_checkpoint(tmp_path / "c" / CHECKPOINT_NAME)["history"]) == 3
