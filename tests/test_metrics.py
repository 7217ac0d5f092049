"""The tracking, spread, transient and disturbance metrics against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.core.exceptions import InputError
from stewart_dyn.sim.metrics import (compared, differs, error_split, first_crossing, paired_difference, recovery_time,
                                 spread, summarize, transient_metrics, window_metrics)


def test_offset_and_dynamic_error_split():
    """Leg 1: +2 mm offset with a +-1 mm square wave; leg 2: -3 mm constant; others 0.
    By hand: offsets (2, -3, 0, 0, 0, 0) mm, leg-mean |offset| 5/6 mm, worst leg -3 mm;
    dynamic RMS sqrt(1/6) mm; RMS^2 = (4 + 1 + 9)/6 mm^2; peak 3 mm."""
    e = np.zeros((4, 6))
    e[:, 0] = 1e-3 * np.array([3.0, 1.0, 3.0, 1.0])
    e[:, 1] = -3e-3
    m = error_split(e)
    assert m["offset_mean_mm"][0] == pytest.approx(5.0 / 6.0)
    assert m["offset_worst_mm"][0] == pytest.approx(-3.0)
    assert m["dynamic_rms_mm"][0] == pytest.approx(np.sqrt(1.0 / 6.0))
    assert m["rms_error_mm"][0] == pytest.approx(np.sqrt(14.0 / 6.0))
    assert m["peak_error_mm"][0] == pytest.approx(3.0)
    # the split is exact: RMS^2 = mean(offset^2) + dynamic RMS^2
    assert m["rms_error_mm"][0] ** 2 == pytest.approx((4.0 + 9.0) / 6.0 + m["dynamic_rms_mm"][0] ** 2)


def test_error_split_is_per_trajectory_and_checks_shapes():
    e = np.zeros((2, 5, 6))
    e[1] = 1e-3
    m = error_split(e)
    np.testing.assert_allclose(m["offset_mean_mm"], [0.0, 1.0])
    np.testing.assert_allclose(m["dynamic_rms_mm"], [0.0, 0.0], atol=1e-12)
    with pytest.raises(InputError, match=r"shape \(N, T, 6\)"):
        error_split(np.zeros((5, 3)))


def test_spread_percentiles_by_hand():
    """1..10: median 5.5; numpy's linear percentile at 5 %: position 0.45 -> 1.45; at 95 %: 9.55."""
    med, lo, hi = spread(np.arange(1.0, 11.0))
    assert (med, lo, hi) == pytest.approx((5.5, 1.45, 9.55))
    assert spread([np.nan, 2.0, 4.0])[0] == pytest.approx(3.0)
    assert np.isnan(spread([np.nan])[0])
    # a never-recovered seed (inf) counts; a quantile interpolated towards it is inf
    assert spread([1.0, np.inf, np.inf]) == (np.inf, np.inf, np.inf)
    assert spread([1.0, 2.0, 3.0, np.inf]) == (pytest.approx(2.5), pytest.approx(1.15), np.inf)


def test_summarize_names_and_status():
    s = summarize({"rms_error_mm": np.arange(1.0, 11.0), "status": np.array([0.0, 0.0, 2.0])})
    assert s["rms_error_mm"] == pytest.approx(5.5)
    assert s["rms_error_mm_p05"] == pytest.approx(1.45) and s["rms_error_mm_p95"] == pytest.approx(9.55)
    assert s["status"] == 2.0 and "status_p05" not in s


def test_paired_difference_exceeds_the_spread_only_when_it_should():
    """Run a is b + 0.1 with per-seed jitter of 0.01 in both: the paired difference is 0.1
    +- a little (beyond the spread) although the runs' own intervals overlap the noise; a
    run shifted by 0.001 with jitter 0.01 is within it."""
    rng = np.random.default_rng(0)
    common = rng.normal(0.0, 0.5, 10)                           # seed-to-seed variation both share
    b = 1.0 + common
    a = b + 0.1 + rng.normal(0.0, 0.01, 10)
    mid, lo, hi = paired_difference(a, b)
    assert 0.08 < lo <= mid <= hi < 0.12
    assert differs(a, b) and differs(b, a)
    c = b + 0.001 + rng.normal(0.0, 0.01, 10)
    assert not differs(c, b)
    assert "within the noise spread" in compared(c, b) and "beyond" in compared(a, b)
    with pytest.raises(InputError, match="share their seeds"):
        paired_difference(a, b[:5])
    assert paired_difference(a, np.array([1.0])) == spread(a - 1.0)   # a deterministic run


def test_recovery_time_by_hand():
    t = np.arange(6) * 0.1
    d = np.zeros((6, 6))
    d[:, 2] = 1e-3 * np.array([0.5, 0.3, 0.05, 0.2, 0.05, 0.0])   # last outside 0.1 mm: sample 3
    assert recovery_time(t, d)[0] == pytest.approx(0.4)
    assert recovery_time(t, np.zeros((6, 6)))[0] == 0.0
    d[-1, 0] = 1e-3                                                # outside at the end: no recovery
    assert recovery_time(t, d)[0] == np.inf


def test_window_metrics_by_hand():
    """A triangle deviation on leg 3 inside [1, 2) s: peak 2 mm, IAE = sum |d| dt, recovery
    after the last sample above 0.1 mm; samples outside the window do not count."""
    dt = 0.1
    t = np.arange(0.0, 3.0, dt)
    d = np.zeros((len(t), 6))
    d[:, 2] = 1e-3 * np.interp(t, [1.0, 1.2, 1.6], [0.0, 2.0, 0.0])
    d[t < 0.5, 0] = 5e-3                                           # before the window
    m = window_metrics(t, d, 1.0, 2.0)
    assert m["peak_mm"][0] == pytest.approx(2.0)
    inside = (t >= 1.0 - 1e-9) & (t < 2.0 - 1e-9)
    assert m["iae_mm_s"][0] == pytest.approx(1e3 * np.abs(d[inside, 2]).sum() * dt)
    assert m["iae_mm_s"][0] == pytest.approx(0.6, rel=1e-6)        # (1 + 2 + 1.5 + 1 + 0.5) mm x 0.1 s
    # the last sample above 0.1 mm is t = 1.5 (0.5 mm); the next is 1.6 -> 0.6 s after 1.0
    assert m["recovery_s"][0] == pytest.approx(0.6)
    with pytest.raises(InputError, match="holds no sample"):
        window_metrics(t, d, 5.0, 6.0)


def test_transient_excludes_the_initial_condition():
    """A release from -40 mm with a 5 mm overshoot on leg 1 and a monotone approach on the
    others: the overshoot is 5 mm (not the initial 40 mm), the peak after the window the
    late residual, the settling time the last exit from 1 mm."""
    t = np.arange(0.0, 2.0, 0.01)
    e = np.zeros((len(t), 6))
    e[:, 0] = -0.04 * np.cos(2 * np.pi * t / 0.8) * np.exp(-t / 0.3)
    e[:, 1:] = (-0.04 * np.exp(-t / 0.1))[:, None]
    k = first_crossing(e)[0]
    assert k[0] == int(np.argmax(e[:, 0] >= 0)) and np.all(k[1:] == len(t))
    m = transient_metrics(t, e, window=1.0, tolerance=1e-3)
    assert m["overshoot_mm"][0] == pytest.approx(1e3 * e[k[0]:, 0].max())
    assert 1.0 < m["overshoot_mm"][0] < 40.0
    assert m["peak_after_window_mm"][0] == pytest.approx(1e3 * np.abs(e[t >= 1.0 - 1e-9]).max())
    outside = np.nonzero(np.abs(e).max(axis=1) > 1e-3)[0][-1]
    assert m["settling_s"][0] == pytest.approx(t[outside + 1])


def test_evaluate_plant_spreads_over_distinct_noise_seeds(platform):
    """Ten seeds in one batch on the noisy (experiment) plant: every trajectory its own noise
    stream (distinct metrics), the table's median inside the 90 % interval, the first seed
    the single-seed run; on the noise-free simulation plant one deterministic trajectory."""
    from stewart_dyn.scenario.loader import load_scenario
    from stewart_dyn.control import RobustnessWarning
    from stewart_dyn.studies.evaluation import Run, evaluate_plant
    from stewart_dyn.studies.evaluation_notes import robustness_note
    from stewart_dyn.hydraulics import NominalCylinder
    from stewart_dyn.sim.plant import PlantConfig
    from stewart_dyn.model.split import linear_split
    from stewart_dyn.model.symbolic import build_symbolic_model
    from stewart_dyn.model.trajectory import paper_roll_translation
    nominal = linear_split(platform, build_symbolic_model(platform), NominalCylinder()).nominal
    ref = paper_roll_translation(platform, duration=1.0, hold=0.5)
    config, design = PlantConfig.for_evaluation("experiment"), load_scenario().design
    assert config.sensor.noise_std > 0
    runs = {"SMC": Run("smc")}
    ev = evaluate_plant(platform, config, nominal, design, ref, runs=runs, progress=None, seeds=10)
    per = ev.per_seed["SMC"]
    assert ev.seeds == 10 and per["rms_error_mm"].shape == (10,)
    assert len(np.unique(per["rms_error_mm"])) == 10 and len(np.unique(per["input_total_variation_V"])) == 10
    m = ev.metrics["SMC"]
    assert m["rms_error_mm_p05"] < m["rms_error_mm"] < m["rms_error_mm_p95"]
    assert m["rms_error_mm"] == pytest.approx(np.median(per["rms_error_mm"]))
    assert ev.results["SMC"].y.shape[0] == 1                       # figures keep the first seed
    one = evaluate_plant(platform, config, nominal, design, ref, runs=runs, progress=None, seeds=1)
    assert one.metrics["SMC"]["rms_error_mm"] == pytest.approx(per["rms_error_mm"][0], rel=1e-12)
    sim = evaluate_plant(platform, PlantConfig.for_evaluation("simulation"), nominal, design, ref, runs=runs,
                         progress=None, seeds=10)
    assert sim.per_seed["SMC"]["rms_error_mm"].shape == (1,)
    assert sim.metrics["SMC"]["rms_error_mm_p05"] == sim.metrics["SMC"]["rms_error_mm_p95"]
    with pytest.warns(RobustnessWarning):
        paper = evaluate_plant(platform, config, nominal, design, ref, runs={"paper": Run("smcspo", mode="paper")},
                               progress=None, seeds=2)
    g, m = paper.gains["paper"], paper.metrics["paper"]
    assert m["robustness_ratio"] == pytest.approx(g.K * g.eps_o / g.k1 ** 2) and m["robust_condition"] == 0.0
    assert np.isnan(ev.metrics["SMC"]["robust_condition"])
    assert "VIOLATE" in robustness_note({"experiment": paper}) and "paper (K eps_o/k1^2" in robustness_note(
        {"experiment": paper})
    with pytest.raises(InputError, match=r"seeds .* integer >= 1, got 0"):
        evaluate_plant(platform, config, nominal, design, ref, runs=runs, progress=None, seeds=0)


def test_verdict_picks_the_best_rows_and_ranks_the_modelling_choices():
    """The verdict of a synthetic tracking table: the best rows on error and activity, SMCSPO
    against the best SMC baseline with the paired spread, and the diagnostic rows ranked by
    how far they move SMCSPO's RMS error (hand-computed)."""
    from stewart_dyn.studies.evaluation import PAPER_SMC, PlantEvaluation
    from stewart_dyn.studies.evaluation_notes import verdict_note, verdict_row
    rms = {"SMC": 0.30, "SMC filtered": 0.25, PAPER_SMC: 9.0, "SMCSPO": 0.20, "SMCSPO paper design": 0.40,
           "SMCSPO paper GA": 0.10, "SMCSPO zero-lap valve": 0.15, "SMCSPO without dead-band compensation": 0.70,
           "SMCSPO no delay": 0.19, "SMC filtered zero-lap valve": 0.35}
    tv = {"SMC": 100.0, "SMC filtered": 50.0, PAPER_SMC: 90.0, "SMCSPO": 30.0, "SMCSPO paper design": 35.0,
          "SMCSPO paper GA": 200.0}
    seeds = np.array([-1e-3, 0.0, 1e-3])
    ev = PlantEvaluation(plant="p", metrics={k: {"rms_error_mm": v, "input_total_variation_V": tv.get(k, 40.0)}
                                             for k, v in rms.items()},
                         per_seed={k: {"rms_error_mm": v + seeds} for k, v in rms.items()})
    row = verdict_row(ev)
    assert row["best on RMS error"] == "SMCSPO paper GA (0.100 mm, seeds 5-95 % 0.099-0.101)"   # +-0.9e-3 mm
    assert row["best on input activity"] == "SMCSPO (30 V)"
    assert row["best SMC"] == "SMC filtered: 0.250 mm, 50 V"
    assert row["SMCSPO - best SMC (RMS)"] == "-0.050 mm [-0.050, -0.050], beyond the noise spread"
    assert row["largest effects on SMCSPO (RMS change)"] == ("without dead-band compensation +0.500 mm; "
                                                             "zero-lap valve -0.050 mm; no delay -0.010 mm")
    assert row["SMCSPO - SMC filtered under alternatives (RMS)"] == "zero-lap valve: -0.200 mm"
    assert verdict_note([row]).count("SMCSPO tracks better") == 1
