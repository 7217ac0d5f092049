"""Issue 13: the drawn experiment plant (parameter states) against independent references,
the tolerance file's validation, seeding, the Monte-Carlo study's resume and the robust
GA's quantile fitness."""

from __future__ import annotations

import importlib.util
import re
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from stewart_dyn import Platform
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.control import build_controller
from stewart_dyn.studies.evaluation import RUNS, run_gains
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.hydraulics import NominalCylinder, equilibrium_state, steady_motion
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics, rk4_step
from stewart_dyn.studies.robustness import PlantSpread, payload_reference
from stewart_dyn.sim.drawn_parameters import N_PARAMETER_STATES, nominal_parameters, parameter_index, payload_function
from stewart_dyn.studies.robustness.spread import default_spread_path
from stewart_dyn.studies.robustness.checkpoint import read_checkpoint, write_checkpoint
from stewart_dyn.studies.robustness.study import METRICS, StudyInputs, run_study
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import LegReference, paper_roll_translation
from stewart_dyn.tuning import TuningSettings
from stewart_dyn.tuning.robust import RobustFitness, plant_quantile


@pytest.fixture(scope="module")
def setup():
    plat = Platform.from_urdf()
    sym = build_symbolic_model(plat)
    config = PlantConfig.for_evaluation("experiment")
    spread = PlantSpread.from_toml()
    nominal = linear_split(plat, sym, NominalCylinder.from_servo(config.hydraulics, basis="velocity")).nominal
    ref = paper_roll_translation(plat, duration=0.6, hold=0.3)
    return plat, sym, config, spread, nominal, ref


def _random_state(rng, plat, n_par=None):
    q = plat.home_pose + rng.normal(0.0, 0.02, 6)
    z = np.tile([0.0, 0.3, 9e6, 12e6], 6) + np.tile([0.0, 0.0, 1e5, 1e5], 6) * rng.normal(size=24)
    z[0::4] = rng.uniform(-0.4, 0.4, 6)
    return np.concatenate([q, rng.normal(0.0, 0.05, 6), z])


def test_zero_spread_reproduces_the_nominal_plant(setup):
    """Undrawn parameters: the same derivatives (bitwise) and the same closed-loop run."""
    plat, sym, config, spread, nominal, ref = setup
    f0 = continuous_dynamics(sym, plat, config)
    f1 = continuous_dynamics(sym, plat, replace(config, spread=spread))
    assert f1.size1_in(0) == f0.size1_in(0) + N_PARAMETER_STATES
    par = nominal_parameters(config.hydraulics, payload_reference(plat)[1])
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, u = _random_state(rng, plat), rng.normal(0.0, 3.0, 6)
        a, b = (np.array(v).ravel() for v in f0(x, u))
        c, d = (np.array(v).ravel() for v in f1(np.concatenate([x, par]), u))
        np.testing.assert_array_equal(c[:36], a)
        np.testing.assert_array_equal(d, b)
        assert np.all(c[36:] == np.eye(N_PARAMETER_STATES)[parameter_index("clock")])
    gains = run_gains(RUNS["SMCSPO"], load_scenario().design, nominal, 0.01)
    results = [ClosedLoop(plat, cfg, build_controller("smcspo", gains), block=1).run(ref, seed=2)
               for cfg in (config, replace(config, spread=spread))]
    np.testing.assert_allclose(results[1].l, results[0].l, rtol=0, atol=1e-12)
    np.testing.assert_allclose(results[1].u, results[0].u, rtol=0, atol=1e-9)


def test_null_bias_is_a_command_offset_of_that_leg_only(setup):
    """A null bias b on leg 2 with zero command = the nominal plant with leg 2 commanded
    b U_max (all derivatives equal); the other legs' spools see no command."""
    plat, sym, config, spread, _, _ = setup
    f0 = continuous_dynamics(sym, plat, config)
    f1 = continuous_dynamics(sym, plat, replace(config, spread=spread))
    par = nominal_parameters(config.hydraulics, payload_reference(plat)[1])
    b = 0.02
    par[parameter_index("null_bias").start + 1] = b
    x = _random_state(np.random.default_rng(5), plat)
    u = np.zeros(6)
    u[1] = b * config.hydraulics.command_max
    biased = np.array(f1(np.concatenate([x, par]), np.zeros(6))[0]).ravel()
    np.testing.assert_allclose(biased[:36], np.array(f0(x, u)[0]).ravel(), rtol=1e-14, atol=1e-12)
    unbiased = np.array(f0(x, np.zeros(6))[0]).ravel()
    spool_acc = slice(12 + 1, 36, 4)
    changed = np.nonzero(biased[spool_acc] != unbiased[spool_acc])[0]
    assert changed.tolist() == [1]


def test_null_bias_drifts_the_open_loop_platform_at_the_predicted_velocity(setup):
    """All six valves biased by b, no command, loaded start: the legs extend at the steady
    velocity of opening b against their static load (hydraulics.steady_motion). An opening
    of 8 % beyond the lands' overlap keeps the drift (37 mm/s) clear of the Stribeck range (v_S = 10 mm/s), where friction's
    falling branch makes a slow drift stick-slip instead of steady."""
    plat, sym, config, spread, _, _ = setup
    hyd = config.hydraulics
    f = continuous_dynamics(sym, plat, replace(config, spread=spread))
    par = nominal_parameters(hyd, payload_reference(plat)[1])
    b = hyd.valve_overlap + 0.08 * (1.0 - hyd.valve_overlap)   # an 8 % opening beyond the 3 % lap
    par[parameter_index("null_bias")] = b
    q0 = plat.home_pose
    hold = plat.inverse_dynamics(q0, np.zeros(6), np.zeros(6))
    z0 = equilibrium_state(hyd, hold).T.reshape(-1)
    x = np.concatenate([q0, np.zeros(6), z0, par])
    step = rk4_step(f, config.plant_dt, 40)          # 10 ms per call
    for _ in range(50):                              # 0.5 s
        x = np.array(step(x, np.zeros(6))[0]).ravel()
    ld = plat.jacobian(x[:6]) @ x[6:12]
    expected = np.array([steady_motion(hyd, b, load_force=h).velocity for h in hold])
    assert np.all(ld > 0)
    np.testing.assert_allclose(ld, expected, rtol=0.01)


def test_payload_against_pinocchio_with_the_added_body(setup, tmp_path):
    """A point mass fixed to the platform: the terms added to M, C qd and G equal the
    difference of Pinocchio's task-space dynamics with and without that body in the URDF."""
    plat, *_ = setup
    m, c = 23.0, np.array([0.12, -0.07, 0.41])
    text = Path(plat.urdf_path).read_text()
    body = (f'  <link name="extra_mass"><inertial><origin xyz="0 0 0"/><mass value="{m}"/>'
            '<inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>\n'
            '  <joint name="extra_mount" type="fixed"><parent link="platform"/><child link="extra_mass"/>'
            f'<origin xyz="{c[0]} {c[1]} {c[2]}"/></joint>\n')
    urdf = tmp_path / "with_mass.urdf"
    urdf.write_text(re.sub(r"</robot>\s*$", body + "</robot>\n", text))
    plat2 = Platform.from_urdf(urdf)
    fn = payload_function(np.array(plat.model.gravity.linear))
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = plat.home_pose + np.concatenate([rng.normal(0, 0.05, 3), rng.normal(0, 0.08, 3)])
        qd = rng.normal(0.0, 0.3, 6)
        M1, C1, G1 = plat.task_space_dynamics(q, qd)
        M2, C2, G2 = plat2.task_space_dynamics(q, qd)
        dM, dh, dG = (np.array(v) for v in fn(q, qd, m, c))
        np.testing.assert_allclose(dM, M2 - M1, rtol=0, atol=1e-9 * np.abs(M1).max())
        np.testing.assert_allclose(dh.ravel(), C2 @ qd - C1 @ qd, rtol=0, atol=1e-9 * np.abs(C1 @ qd).max())
        np.testing.assert_allclose(dG.ravel(), G2 - G1, rtol=0, atol=1e-9 * np.abs(G1).max())
    mass, com = payload_reference(plat)
    assert mass == 80.0 and np.allclose(com, [0.0, 0.0, 0.35])


def test_disturbance_profile(setup):
    """The pulse acts on its leg inside its window only; the step adds its mass."""
    plat, sym, config, spread, _, _ = setup
    from stewart_dyn.sim.drawn_parameters import disturbance
    par = spread.with_disturbance(nominal_parameters(config.hydraulics, payload_reference(plat)[1]))
    p = ca.SX.sym("p", N_PARAMETER_STATES)
    fn = ca.Function("d", [p], list(disturbance(p)))
    d = dict(spread.disturbance)
    for t, mass, force in ((0.0, 0.0, 0.0), (d["step_time"] + 0.1, d["step_mass"], 0.0),
                           (d["pulse_time"] + 0.5 * d["pulse_width"], d["step_mass"], d["pulse_force"]),
                           (d["pulse_time"] + d["pulse_width"] + 0.05, d["step_mass"], 0.0)):
        par[parameter_index("clock")] = t
        m, f = (np.array(v).ravel() for v in fn(par))
        assert m[0] == pytest.approx(mass)
        assert f[d["pulse_leg"] - 1] == pytest.approx(force) and np.all(np.delete(f, d["pulse_leg"] - 1) == 0)


def test_draws_are_seeded_and_independent_of_the_count(setup):
    plat, _, config, spread, nominal, _ = setup
    a = spread.draw(6, 4, hydraulics=config.hydraulics, platform=plat)
    b = spread.draw(3, 4, hydraulics=config.hydraulics, platform=plat)
    c = spread.draw(3, 5, hydraulics=config.hydraulics, platform=plat)
    np.testing.assert_array_equal(a.parameters[:3], b.parameters)
    np.testing.assert_array_equal(a.m_tl_scale[:3], b.m_tl_scale)
    assert not np.allclose(b.parameters, c.parameters)
    tol = spread.tolerance("leg", "flow_gain")
    fg = a.parameters[:, parameter_index("flow_gain")]
    assert np.all((fg >= tol.low) & (fg <= tol.high)) and len(np.unique(fg)) == fg.size
    assert np.allclose(a.nominal(nominal, 2).m_tl, nominal.m_tl * a.m_tl_scale[2][:, None])
    zero = spread.without_spread().draw(2, 1, hydraulics=config.hydraulics, platform=plat)
    assert np.allclose(zero.parameters[:, parameter_index("flow_gain")], 1.0)
    assert np.all(zero.parameters[:, parameter_index("payload_mass")] == 0.0)


@pytest.mark.parametrize("text, match", [
    ("[leg.flow_gain]\nlow = 3.0\n", r"leg\.flow_gain\.low = 3\.0 lies outside the allowed range \[0\.5, 2\]"),
    ("[leg.flow_gain]\nlow = 1.2\n", r"leg\.flow_gain\.low = 1\.2 must be <= leg\.flow_gain\.high = 1\.1"),
    ("[leg.null_bias]\nunit = \"%\"\n", r"leg\.null_bias\.unit = '%' must be '-'"),
    ("[leg.hysteresis]\ndistribution = \"normal\"\n", r"distribution = 'normal'; allowed: \['uniform', 'loguniform'\]"),
    ("[leg.valve_leakage]\nlow = 0.0\n", r"must be > 0 for a loguniform draw"),
    ("[leg.friction]\nlow = 1.0\n", r"unknown field leg\.friction"),
    ("[valve]\nx = 1\n", r"unknown table \[valve\]"),
    ("[plant.pump_flow]\nsource = \"\"\n", r"plant\.pump_flow\.source must say where"),
    ("[plant.payload_mass]\nspread = 2\n", r"\[plant\.payload_mass\] has unknown fields \['spread'\]"),
    ("[disturbance]\npulse_leg = 7\n", r"disturbance\.pulse_leg = 7 lies outside the allowed range \[1, 6\]"),
    ("[leg.flow_gain\n", r"not valid TOML"),
])
def test_bad_spread_files_name_file_field_value_and_range(tmp_path, text, match):
    path = tmp_path / "spread.toml"
    path.write_text(text)
    with pytest.raises(ConfigurationError, match=match) as info:
        PlantSpread.from_toml(path)
    assert str(path) in str(info.value)


def test_packaged_spread_states_units_and_sources():
    spread = PlantSpread.from_toml()
    assert spread.source == str(default_spread_path())
    assert all(t.source and t.unit for _, t in spread.tolerances)


def test_bad_scenario_and_config(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[robustness]\nplants = 0\n")
    with pytest.raises(ConfigurationError, match=r"robustness\.plants = 0 lies outside"):
        load_scenario(path)
    with pytest.raises(ConfigurationError, match="experiment plant only"):
        PlantConfig.simulation(spread=PlantSpread.from_toml())


def test_plant_quantile():
    v = np.array([[3.0, 1.0, 2.0, 4.0], [1.0, np.inf, 2.0, 3.0], [np.inf, np.inf, 1.0, 0.5]])
    np.testing.assert_array_equal(plant_quantile(v, 0.5, axis=1), [2.0, 2.0, 1.0])
    np.testing.assert_array_equal(plant_quantile(v, 0.75, axis=1), [3.0, 3.0, np.inf])
    np.testing.assert_array_equal(plant_quantile(v, 1.0, axis=1), [4.0, np.inf, np.inf])
    with pytest.raises(ConfigurationError):
        plant_quantile(v, 0.0)


def test_robust_fitness_is_the_quantile_of_per_plant_runs(setup):
    """RobustFitness' S_e of each (design, plant) equals a separate one-plant rollout, and
    its fitness is W / (1 + Q_q) of them."""
    plat, _, config, spread, nominal, ref = setup
    plants = spread.draw(3, 21, hydraulics=config.hydraulics, platform=plat)
    settings = TuningSettings(plant="experiment", lambda_d=(10.0, 30.0), eps_s=3.5, duration=float(ref.t[-1]),
                              hold=ref.hold_duration, delay_samples=1, design_mode="paper")
    fit = RobustFitness(settings, plants, spread, quantile=0.6, platform=plat, nominal=nominal, reference=ref)
    X = np.array([[15.0], [25.0]])
    se, invalid = fit.sliding_errors(X)
    ev = fit.evaluate(X)
    assert not invalid.any() and se.shape == (2, 3)
    loop = ClosedLoop(plat, replace(config, spread=spread), build_controller("smcspo", fit.gains({"lambda_d": 20.0,
                      "beta": 1.0, "eps_o": 0.0135, "eps_s": 3.5})), block=1)
    for i, lam in enumerate(X[:, 0]):
        for k in range(3):
            g = fit.plant_gains(settings.decode([lam]))[k]
            res = loop.run(ref, params=g.param_vector(), seed=settings.seed, streams=[k],
                           plant_parameters=plants.parameters[k])
            assert se[i, k] == pytest.approx(np.abs(res.diag["s_hat"][0][ref.motion]).sum(), rel=1e-12)
    np.testing.assert_allclose(ev.fitness, 1.0 / (1.0 + np.sort(se, axis=1)[:, 1]), rtol=1e-12)


def test_study_resume_gives_the_same_result(setup, tmp_path, monkeypatch):
    plat, _, config, spread, nominal, ref = setup
    plants = spread.draw(4, 2, hydraulics=config.hydraulics, platform=plat)
    design = load_scenario().design
    inputs = StudyInputs(replace(config, spread=spread), spread, plants, nominal, design, ref,
                         {"SMCSPO": RUNS["SMCSPO"]})
    full = run_study(inputs, batch=2, out=tmp_path, platform=plat, log=None)
    ckpt = tmp_path / "robustness_checkpoint.npz"
    done = read_checkpoint(ckpt, inputs.fingerprint(), METRICS)
    assert len(done) == 4
    # a disturbance unit runs its plants with and without the disturbance: the undisturbed
    # half is the fig6 unit of the same plants, written with it (2 rollouts for 4 units)
    first = sorted(done)[0]
    assert first.startswith("SMCSPO|disturbance|0-2")
    twin = first.replace("|disturbance|", "|fig6|")
    write_checkpoint(ckpt, inputs.fingerprint(), {k: done[k] for k in (first, twin)}, METRICS)  # killed after one unit
    import stewart_dyn.studies.robustness.study as study
    calls = []
    real = study.run_unit
    monkeypatch.setattr(study, "run_unit", lambda *a, **k: calls.append(a[0].unit_key(a[1])) or real(*a, **k))
    resumed = run_study(inputs, batch=2, out=tmp_path, resume=True, platform=plat, log=None)
    assert first not in calls and calls == [first.replace("0-2", "2-4")]
    for key, metrics in full.metrics.items():
        for name, values in metrics.items():
            np.testing.assert_array_equal(resumed.metrics[key][name], values)
    calls.clear()
    more = replace(inputs, runs={**inputs.runs, "SMC": RUNS["SMC"]})       # one more run: its units only
    wider = run_study(more, batch=2, out=tmp_path, resume=True, platform=plat, log=None)
    assert len(calls) == 2 and all(c.startswith("SMC|disturbance") for c in calls)
    np.testing.assert_array_equal(wider.metrics[("SMCSPO", "fig6")]["rms_mm"], full.metrics[("SMCSPO", "fig6")]["rms_mm"])
    other = replace(inputs, seed=3)
    with pytest.raises(ConfigurationError, match="other inputs"):
        run_study(other, batch=2, out=tmp_path, resume=True, platform=plat, log=None)
    assert full.summary()[0]["plants"] == 4
    ckpt.write_bytes(b"\x80\x04 not a zip")
    with pytest.raises(ConfigurationError, match="cannot read robustness checkpoint"):
        read_checkpoint(ckpt, inputs.fingerprint(), METRICS)


def test_one_batch_runs_different_plants(setup):
    """Trajectories of one batch with different drawn plants differ; identical ones agree."""
    plat, _, config, spread, nominal, ref = setup
    plants = spread.draw(2, 8, hydraulics=config.hydraulics, platform=plat)
    gains = run_gains(RUNS["SMCSPO"], load_scenario().design, nominal, 0.01)
    loop = ClosedLoop(plat, replace(config, spread=spread), build_controller("smcspo", gains), block=1)
    res = loop.run(LegReference.concatenate([ref] * 3), seed=1, streams=[0, 0, 0],
                   plant_parameters=plants.parameters[[0, 1, 0]])
    np.testing.assert_array_equal(res.l[0], res.l[2])
    assert np.abs(res.l[0] - res.l[1]).max() > 1e-6
    assert np.allclose(res.x[0, :, -1], ref.t)          # the plant clock


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="dask.distributed not installed")
def test_dask_workers_give_the_local_result(setup):
    from distributed import LocalCluster
    plat, _, config, spread, nominal, ref = setup
    plants = spread.draw(4, 6, hydraulics=config.hydraulics, platform=plat)
    inputs = StudyInputs(replace(config, spread=spread), spread, plants, nominal, load_scenario().design,
                         ref, {"SMC filtered": RUNS["SMC filtered"]})
    local = run_study(inputs, batch=2, scenarios=("disturbance",), platform=plat, log=None)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = run_study(inputs, batch=2, scenarios=("disturbance",), scheduler=cluster.scheduler_address,
                           log=None)
    for name, values in local.metrics[("SMC filtered", "disturbance")].items():
        np.testing.assert_array_equal(remote.metrics[("SMC filtered", "disturbance")][name], values)
    with pytest.raises(ConfigurationError, match="scheduler address"):
        run_study(inputs, batch=2, scheduler="localhost:1", log=None)


def test_outputs_and_report_section(setup, tmp_path):
    """Figures (PNG + SVG), tables and the HTML section from a study's metrics."""
    from stewart_dyn.studies.robustness.plots import study_section, write_outputs
    from stewart_dyn.studies.robustness.study import StudyResult
    plat, _, config, spread, _, _ = setup
    plants = spread.draw(12, 1, hydraulics=config.hydraulics, platform=plat)
    rng = np.random.default_rng(0)
    runs = ["SMC", "SMCSPO"]
    from stewart_dyn.studies.robustness.disturbance import DISTURBANCE_METRICS
    metrics = {(r, s): {"rms_mm": rng.lognormal(0, 0.3, 12), "peak_mm": rng.lognormal(1.2, 0.3, 12),
                        "tv_V": rng.lognormal(3, 0.2, 12), "status": np.r_[np.zeros(11), 2.0],
                        "robust_condition": np.full(12, np.nan) if r == "SMC" else np.r_[np.zeros(3), np.ones(9)]}
                       | {k: (rng.lognormal(0, 0.3, 12) if s == "disturbance" else np.full(12, np.nan))
                          for k in DISTURBANCE_METRICS}
               for r in runs for s in ("fig6", "disturbance")}
    metrics[("SMC", "disturbance")]["step_recovery_s"][:6] = np.inf          # 6 of 12 plants never recover
    metrics[("SMC", "disturbance")]["step_observer_saturated"][:] = np.nan     # no observer
    result = StudyResult(runs, ["fig6", "disturbance"], plants, metrics, failure_rms_mm=2.0, failure_peak_mm=10.0,
                         disturbance=dict(spread.disturbance))
    rows = result.summary()
    assert rows[0]["not_ok"] == 1 and rows[0]["failure_rate"] >= 1 / 12
    assert rows[1]["robust_condition_violated"] == pytest.approx(0.25) and np.isnan(rows[0]["robust_condition_violated"])
    assert np.isnan(rows[0]["pulse_peak_mm_median"]) and rows[2]["step_recovery_s_q90"] == np.inf
    from stewart_dyn.studies.robustness.plots import disturbance_rows
    table = disturbance_rows(result)
    assert [(r["controller"], r["event"]) for r in table] == [("SMC", "step"), ("SMC", "pulse"), ("SMCSPO", "step"),
                                                              ("SMCSPO", "pulse")]
    assert table[0]["not recovered"] == "50 %" and table[2]["robustness condition violated"] == "25 % of plants"
    assert table[0]["observer / controller saturated (median)"].startswith("- / ")     # the SMC has no observer
    paths = write_outputs(result, tmp_path)
    for key in ("box", "cdf", "drivers"):
        assert paths[key].exists() and paths[key].with_suffix(".svg").exists()
    assert paths["summary"].read_text().count("\n") == 5
    html = study_section(result, paths)
    assert html.count("<img") == 3 and "Robustness" in html and "Disturbance windows" in html
    assert "10 kN pulse on leg 1 at 6 s" in html


def test_flow_cap_and_hysteresis_band(setup):
    """Pump limit: every supply-land flow scaled by Q_p / demand (the orifice law by hand);
    play: inside the band the spool gets no drive, outside it the drive is the excess."""
    from stewart_dyn.sim.drawn_parameters import spread_hydraulics
    plat, _, config, _, _, _ = setup
    h = config.hydraulics
    par = nominal_parameters(h, payload_reference(plat)[1])
    xv, pa, pb = np.linspace(0.1, 0.6, 6), np.full(6, 8e6), np.full(6, 11e6)
    state = np.column_stack([xv, np.zeros(6), pa, pb]).reshape(-1)
    u, x, v = np.zeros(6), np.zeros(6), np.full(6, 0.01)

    def land(a, dp):
        return h.orifice_coefficient * a * dp / (dp**2 + h.laminar_pressure**2) ** 0.25 + h.valve_leakage * dp
    ps, pt = h.supply_pressure, h.tank_pressure
    a = (xv - h.valve_overlap) / (1.0 - h.valve_overlap)          # the opening beyond the lap
    demand = np.sum(land(a, ps - pa) + land(0.0, ps - pb))
    par[parameter_index("pump_flow")] = 0.5 * demand
    zdot = np.array(spread_hydraulics(h, ca.DM(state), ca.DM(u), ca.DM(x), ca.DM(v), ca.DM(par))[0]).reshape(6, 4)
    q_a = 0.5 * land(a, ps - pa) - land(0.0, pa - pt) - h.internal_leakage * (pa - pb)
    vol_a = h.dead_volume_a + h.piston_area * 0.5 * h.stroke
    np.testing.assert_allclose(zdot[:, 2], h.bulk_modulus / vol_a * (q_a - h.piston_area * v), rtol=1e-12)
    par[parameter_index("hysteresis")] = 0.04
    state = np.column_stack([np.array([0.0, 0.01, -0.01, 0.03, -0.05, 0.019]), np.full(6, 0.2), pa, pb]).reshape(-1)
    zdot = np.array(spread_hydraulics(h, ca.DM(state), ca.DM(u), ca.DM(x), ca.DM(v), ca.DM(par))[0]).reshape(6, 4)
    w, damping = h.valve_natural_frequency, -2.0 * h.valve_damping * h.valve_natural_frequency * 0.2
    excess = np.array([0.0, 0.0, 0.0, -0.01, 0.03, 0.0])        # beyond the +-0.02 half band
    np.testing.assert_allclose(zdot[:, 1], w * w * excess + damping, rtol=1e-12, atol=1e-9)


@pytest.mark.slow
def test_command_line_study_and_resume(tmp_path):
    """``stewart-dyn robustness`` end to end on 2 plants, then ``--resume`` gives the same tables."""
    from stewart_dyn.cli import main
    cfg = tmp_path / "small.toml"
    cfg.write_text("[robustness]\nplants = 2\nbatch = 2\ntuning = false\n")
    out = tmp_path / "out"
    assert main(["robustness", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    first = (out / "tables" / "robustness_summary.csv").read_text()
    assert (out / "figures" / "robustness_cdf.svg").exists() and (out / "robustness.html").exists()
    assert main(["robustness", "--config", str(cfg), "--out", str(out), "--quiet", "--resume"]) == 0
    assert (out / "tables" / "robustness_summary.csv").read_text() == first
    assert main(["robustness", "--config", str(cfg), "--out", str(out), "--quiet", "--resume", "--seed", "4"]) == 2


def test_disturbance_windows_and_metrics_by_hand():
    """Windows from each event to the next (in time order) or the motion's end; the metrics
    of the deviation from the undisturbed twin, the saturations of the disturbed half."""
    from types import SimpleNamespace

    from stewart_dyn.studies.robustness.disturbance import disturbance_metrics, disturbance_windows
    d = {"step_time": 2.0, "pulse_time": 6.0}
    w = disturbance_windows(d, 10.0)
    assert w["step"] == (2.0, 6.0) and w["pulse"][0] == 6.0 and w["pulse"][1] == pytest.approx(10.0)
    assert disturbance_windows({"step_time": 5.0, "pulse_time": 1.0}, 8.0)["pulse"] == (1.0, 5.0)
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 0.5), 9)
    undisturbed = np.full((1, len(t), 6), 3e-4)                    # the motion's own error: cancels
    disturbed = undisturbed.copy()
    disturbed[0, (t >= 6.0) & (t < 7.0), 0] += 2e-3                # 2 mm on leg 1 for 1 s after the pulse
    disturbed[0, t >= 2.0, 1] += 5e-4                              # the step's lasting 0.5 mm offset
    x1 = np.zeros((2, len(t), 6))
    x1[0, t == 6.0, 0] = 1.0                                       # one saturated sample of 9 x 6 in the window
    res = SimpleNamespace(t=t, error=np.concatenate([disturbed, undisturbed]), diag={"x1_tilde": x1})
    m = disturbance_metrics(res, 1, w, np.array([0.5]), np.array([0.1]))
    assert m["pulse_peak_mm"][0] == pytest.approx(2.0)
    assert m["pulse_iae_mm_s"][0] == pytest.approx(2.0 * 1.0 + 0.5 * 0.5 * 7)   # leg 1 for 2 samples, then the step's leg
    assert m["pulse_recovery_s"][0] == np.inf                      # the step's offset stays above 0.1 mm
    assert m["step_peak_mm"][0] == pytest.approx(0.5) and m["step_recovery_s"][0] == np.inf
    assert m["pulse_observer_saturated"][0] == pytest.approx(1 / (9 * 6))
    assert m["step_observer_saturated"][0] == 0.0 and np.isnan(m["pulse_controller_saturated"][0])
    late = disturbance_metrics(res, 1, {"step": (20.0, 30.0)}, np.array([0.5]), np.array([0.1]))
    assert np.isnan(late["step_peak_mm"][0])                        # beyond the reference: not measured


def test_study_pairs_each_disturbed_plant_with_its_undisturbed_twin(setup):
    """The fig6 metrics that come from the disturbance units' twins equal a fig6-only study;
    a 10 kN pulse inside a short motion moves the leg measurably and the window metrics
    exist for the disturbance scenario only."""
    plat, _, config, spread, nominal, ref = setup
    short = replace(spread, disturbance=tuple({**dict(spread.disturbance), "step_time": 0.1,
                                                "pulse_time": 0.3}.items()))
    plants = short.draw(2, 4, hydraulics=config.hydraulics, platform=plat)
    inputs = StudyInputs(replace(config, spread=short), short, plants, nominal, load_scenario().design, ref,
                         {"SMCSPO": RUNS["SMCSPO"]})
    both = run_study(inputs, batch=2, platform=plat, log=None)
    alone = run_study(inputs, batch=2, scenarios=("fig6",), platform=plat, log=None)
    np.testing.assert_allclose(both.metrics[("SMCSPO", "fig6")]["rms_mm"], alone.metrics[("SMCSPO", "fig6")]["rms_mm"],
                               rtol=1e-9)
    dist = both.metrics[("SMCSPO", "disturbance")]
    assert np.all(dist["pulse_peak_mm"] > 0.05) and np.all(dist["pulse_iae_mm_s"] > 0)
    assert np.all(np.isnan(both.metrics[("SMCSPO", "fig6")]["pulse_peak_mm"]))
    assert np.all(np.isin(dist["robust_condition"], (0.0, 1.0)))
    row = next(r for r in both.summary() if r["scenario"] == "disturbance")
    assert row["pulse_peak_mm_median"] == pytest.approx(np.median(dist["pulse_peak_mm"]))


def test_held_parameter_block_gives_the_same_step_to_the_bit(setup):
    """The multirate step of a drawn plant with its parameter block held with the input
    (``held_step(constant=)``) against the same step carrying the block through every stage
    sum: equal to the bit at random states and commands, the clock advanced by the step."""
    from stewart_dyn.sim.integrators import held_step, without_constant_rows
    from stewart_dyn.sim.multirate import held_dynamics, held_multibody_terms
    plat, sym, config, spread, _, _ = setup
    cfg = replace(config, spread=spread)
    slow, fast = held_multibody_terms(sym, plat, cfg, cfg.multibody_dt), held_dynamics(cfg)
    n = fast.size1_in(0)
    rows = slice(n - N_PARAMETER_STATES, n - 1)
    carried = held_step(slow, fast, cfg.plant_dt, 5, 2)
    held = held_step(slow, fast, cfg.plant_dt, 5, 2, constant=rows)
    assert without_constant_rows(fast, rows).name() == fast.name()     # still converted by the mixed lanes
    rng = np.random.default_rng(4)
    params = spread.draw(3, 5, hydraulics=cfg.hydraulics, platform=plat).parameters
    for k in range(3):
        x = np.concatenate([_random_state(rng, plat), spread.with_disturbance(params[k:k + 1])[0]])
        u = rng.uniform(-3.0, 3.0, 6)
        a, b = (np.array(f(x, u)[0]).ravel() for f in (carried, held))
        np.testing.assert_array_equal(a, b)
        assert a[-1] == pytest.approx(x[-1] + 10 * cfg.plant_dt) and np.all(a[rows] == x[rows])
    with pytest.raises(ValueError, match="contiguous"):
        held_step(slow, fast, cfg.plant_dt, 5, 2, constant=slice(0, n, 2))


def test_mixed_lanes_study_agrees_with_float64(setup):
    """The study's rollouts in mixed lanes (``[robustness] precision = "mixed"``) against float64
    (the packaged default) on the same drawn plants: every metric within a small fraction of the
    plant-to-plant spread, statuses equal, and the checkpoint fingerprint tells them apart."""
    plat, _, config, spread, nominal, ref = setup
    assert load_scenario().robustness.precision == "float64"
    plants = spread.draw(4, 2, hydraulics=config.hydraulics, platform=plat)
    inputs = StudyInputs(replace(config, spread=spread), spread, plants, nominal, load_scenario().design, ref,
                         {"SMCSPO": RUNS["SMCSPO"]})
    mixed = replace(inputs, precision="mixed")
    assert mixed.fingerprint() != inputs.fingerprint()
    a = run_study(inputs, batch=4, platform=plat, log=None)
    b = run_study(mixed, batch=4, platform=plat, log=None)
    for key in a.metrics:
        np.testing.assert_array_equal(a.metrics[key]["status"], b.metrics[key]["status"])
        np.testing.assert_allclose(b.metrics[key]["rms_mm"], a.metrics[key]["rms_mm"], rtol=0, atol=2e-3)
        np.testing.assert_allclose(b.metrics[key]["peak_mm"], a.metrics[key]["peak_mm"], rtol=0, atol=5e-3)
        assert not np.array_equal(b.metrics[key]["rms_mm"], a.metrics[key]["rms_mm"])   # another format ran


def test_study_lanes_reproduce_four_lanes_to_the_bit(setup):
    """The study's float64 rollouts run as wide as the CPU's registers (``study_lanes``): 8 and 4
    lanes give the same drawn-plant trajectories to the bit (16 plants, the disturbance on)."""
    from stewart_dyn.sim.simd import native_lanes
    from stewart_dyn.studies.robustness.study import study_lanes
    plat, _, config, spread, nominal, ref = setup
    assert study_lanes("float64") == native_lanes("float64") and study_lanes("mixed") is None
    plants = spread.draw(16, 6, hydraulics=config.hydraulics, platform=plat)
    gains = run_gains(RUNS["SMCSPO"], load_scenario().design, nominal, 0.01)
    runs = [ClosedLoop(plat, replace(config, spread=spread), build_controller("smcspo", gains), lanes=lanes).run(
        LegReference.concatenate([ref] * 16), seed=2, streams=np.arange(16),
        plant_parameters=spread.with_disturbance(plants.parameters)) for lanes in (4, 8)]
    for name in ("l", "u", "x"):
        np.testing.assert_array_equal(getattr(runs[1], name), getattr(runs[0], name), err_msg=name)


def test_log_axes_label_decades_and_two_and_five_only():
    """The study's log axes: minor ticks labelled at 2 and 5 of each decade only (all eight
    labels between 0.5 and 1 mm overlapped on the peak-error panel)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stewart_dyn.studies.robustness.plots import _log_axis
    fig, ax = plt.subplots()
    ax.plot([1, 2], [0.6, 12.0])
    _log_axis(ax.yaxis)
    fig.canvas.draw()
    minor = {t.get_text() for t in ax.yaxis.get_minorticklabels() if t.get_text()}
    major = {t.get_text() for t in ax.yaxis.get_majorticklabels() if t.get_text()}
    plt.close(fig)
    assert {"2", "5"} <= minor and {t.strip("0.") for t in minor} == {"2", "5"}, minor   # 0.2, 5, 20 ...
    assert {"1", "10"} <= major, major
