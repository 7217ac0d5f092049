"""Identification of one axis from recordings (recordings, axis_fit, axis_sim, axis_command).

References: an axis integrated independently with scipy's solve_ivp (smooth Coulomb friction
tanh(v/0.1 mm/s), digital controller with zero-order hold), and the project's two plants
against the project's linear predictions of the leg under test."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.io import savemat
from scipy.signal import butter, sosfiltfilt

from stewart_dyn.cli import main
from stewart_dyn.core.exceptions import ConfigurationError, IdentificationError
from stewart_dyn.identification import load_identification
from stewart_dyn.identification.axis_command import identify_axis
from stewart_dyn.identification.axis_sim import Controller, simulate, validate
from stewart_dyn.identification.linearized import linearized_loop_prediction
from stewart_dyn.identification.on_plant import plant_respond_factory, spool_constants
from stewart_dyn.identification.recordings import (AxisRecording, parse_columns, read_recording,
                                                  recording_from_arrays)
from stewart_dyn.model.split import EXPERIMENT_GAIN, IDENTIFICATION_GAIN
from stewart_dyn.sim.plant import PlantConfig

TRUE = {"m": 90.0, "c": 2000.0, "f_c": 60.0, "f_0": 300.0}
K_GAIN, FS = 90.9, 200.0


def smooth(n: int, band_hz: float, rms: float, seed: int) -> np.ndarray:
    x = sosfiltfilt(butter(2, band_hz, fs=FS, output="sos"), np.random.default_rng(seed).normal(size=n))
    return rms * x / x.std()


def ivp_axis(ctrl: Controller, reference: np.ndarray, *, noise: float = 2e-5, quantum: float = 1e-6,
             delay: int = 0, seed: int = 0):
    """(position recorded, input) of m x'' + c x' + f_c tanh(x'/1e-4) + f_0 = k u, u the
    digital PD law on the recorded (noisy, quantized) position, held over each sample."""
    dt, n = 1.0 / FS, reference.size
    rng = np.random.default_rng(seed + 1)
    state, prev, out, inputs = np.zeros(2), 0.0, np.empty(n), np.empty(n)
    pending = [ctrl.u0] * delay
    for i in range(n):
        y = np.round((state[0] + noise * rng.normal()) / quantum) * quantum
        out[i] = y
        inputs[i] = ctrl.kp * (reference[i] - y) - ctrl.kd * (y - (prev if i else y)) / dt + ctrl.u0
        prev = y
        pending.append(inputs[i])
        u = pending.pop(0)

        def rhs(_t, s, u=u):
            return [s[1], (K_GAIN * u - TRUE["c"] * s[1] - TRUE["f_c"] * np.tanh(s[1] / 1e-4) - TRUE["f_0"])
                    / TRUE["m"]]

        state = solve_ivp(rhs, (0.0, dt), state, method="LSODA", rtol=1e-8, atol=1e-10).y[:, -1]
    return out, inputs


@pytest.fixture(scope="module")
def pd_run():
    n = 1600
    ref = smooth(n, 3.0, 0.02, 3)
    ctrl = Controller(256.0, 4.0, u0=3.3)
    y, u = ivp_axis(ctrl, ref, delay=1)
    return ref, y, u, ctrl


def check(fit, rel: dict[str, float]) -> None:
    for name, tol in rel.items():
        assert fit.theta[name] == pytest.approx(TRUE[name], rel=tol), (name, fit.summary())


@pytest.mark.parametrize("kd", [0.0, 4.0])
def test_closed_loop_without_input_column_recovers_the_axis(kd):
    """P and PD loops: the input rebuilt from reference and position, the loop simulated."""
    n = 1600
    ref = smooth(n, 3.0, 0.02, 1)
    ctrl = Controller(256.0, kd)
    y, _ = ivp_axis(ctrl, ref, seed=int(kd))
    rec = recording_from_arrays(np.arange(n) / FS, y, reference=ref)
    ident = identify_axis(rec, input_gain=K_GAIN, controller=ctrl)
    # inverse dynamics within 5 % (friction 15 %), the output error within 2 % (friction 5 %)
    check(ident.inverse, {"m": 0.05, "c": 0.05, "f_c": 0.15, "f_0": 0.05})
    check(ident.output, {"m": 0.02, "c": 0.02, "f_c": 0.05, "f_0": 0.02})
    assert ident.inverse.delay_samples == 0
    for fit in (ident.inverse, ident.output):
        assert all(fit.std[k] > 0 for k in TRUE) and fit.cond < 20


def test_recorded_input_open_loop_and_delay_and_validation(pd_run):
    """The input column, no controller: open-loop output error on segments; delay found."""
    ref, y, u, ctrl = pd_run
    t = np.arange(y.size) / FS
    rec = recording_from_arrays(t, y, input=u)
    ident = identify_axis(rec, input_gain=K_GAIN)
    assert ident.controller is None and ident.inverse.delay_samples == 1
    check(ident.inverse, {"m": 0.05, "c": 0.05, "f_c": 0.15, "f_0": 0.05})
    check(ident.output, {"m": 0.05, "c": 0.05, "f_c": 0.15, "f_0": 0.05})
    # the offset includes the feed-forward: f_0 of the model, u0 inside u
    n = 1200
    ref2 = smooth(n, 2.0, 0.015, 9)
    y2, u2 = ivp_axis(ctrl, ref2, delay=1, seed=5)
    other = recording_from_arrays(np.arange(n) / FS, y2, input=u2, reference=ref2)
    check_run = validate(ident.output, other, u2, controller=ctrl)
    assert check_run.position_fit > 0.97 and check_run.position_rms < 1e-3
    assert check_run.force_rel_error < 0.1


def test_per_unit_gain_is_the_ratio(pd_run):
    ref, y, u, ctrl = pd_run
    rec = recording_from_arrays(np.arange(y.size) / FS, y, input=u, reference=ref)
    si = identify_axis(rec, input_gain=K_GAIN, controller=ctrl, method="inverse").inverse
    per = identify_axis(rec, controller=ctrl, method="inverse").inverse
    assert per.per_unit_gain and "per unit input gain" in per.summary()
    for name in TRUE:
        assert per.theta[name] * K_GAIN == pytest.approx(si.theta[name], rel=1e-9)
    # central differences: the same axis within 2 % at 200 Hz (their gain error grows with f/fs)
    central = identify_axis(rec, input_gain=K_GAIN, controller=ctrl, method="inverse",
                            derivative="central").inverse
    check(central, {"m": 0.05, "c": 0.05})
    assert central.theta["m"] == pytest.approx(si.theta["m"], rel=0.02)
    with pytest.raises(ConfigurationError, match="derivative must be"):
        identify_axis(rec, controller=ctrl, method="inverse", derivative="forward")


@pytest.mark.parametrize("kind", ["simulation", "experiment"])
def test_project_plants_give_their_linear_prediction(platform, kind):
    """Leg 1 of the project's plants on a ramp with a random reference, P loop; per unit gain
    against the coupled linear prediction (on_plant / linearized): the simulation plant (ideal
    sensor) within 8 %, the experiment plant (20 um noise, 1 um quantization, one-sample command
    delay, given; its valve's lags are outside the axis model) c/k within 6 %, m/k 15 %."""
    config = PlantConfig.simulation() if kind == "simulation" else PlantConfig.experiment()
    kp, hold, damp = ((IDENTIFICATION_GAIN, 4320.0, 43.2) if kind == "simulation"
                      else (EXPERIMENT_GAIN, EXPERIMENT_GAIN, 0.6))
    respond = plant_respond_factory(platform, config, kp, ramp_speed=0.015, hold_gain=hold,
                                    hold_damping=damp, start_offset=0.1)(0, "expansion")
    n = 1500
    t = np.arange(n) * config.control_dt
    sos = butter(2, 2.0, fs=1 / config.control_dt, output="sos")
    r = sosfiltfilt(sos, np.random.default_rng(0).normal(size=n))
    r = 0.003 * r / r.std() + 0.015 * t
    rec = recording_from_arrays(t, respond(r), reference=r)
    delay = None if kind == "simulation" else config.delay.loop_samples
    ident = identify_axis(rec, controller=Controller(kp), delay=delay)
    wn, z, g = linearized_loop_prediction(platform, config, kp, 0, "expansion", hold_gain=hold,
                                          hold_damping=damp)
    k_sv = spool_constants(config)[0, 0]
    m_pred = kp / (g * wn**2)                       # per unit gain: M_TL/K_SV
    c_pred = 2 * z * wn * m_pred
    tol_m, tol_c = (0.08, 0.08) if kind == "simulation" else (0.15, 0.06)
    assert ident.output.theta["m"] == pytest.approx(m_pred, rel=tol_m), ident.output.summary()
    assert ident.output.theta["c"] == pytest.approx(c_pred, rel=tol_c), ident.output.summary()
    assert k_sv > 0 and ident.output.rel_residual < 0.05
    # the valve's lags: the inverse dynamics alone is far off there, and the result says so
    assert ("methods_disagree" in ident.output.flags) == (kind == "experiment")


# --- bad recordings --------------------------------------------------------------------------

def good(n=800):
    t = np.arange(n) / FS
    return t, smooth(n, 3.0, 0.01, 2), smooth(n, 3.0, 1.0, 4)


def test_nan_non_uniform_mm_and_still_are_errors():
    t, x, u = good()
    bad = x.copy()
    bad[17] = np.nan
    with pytest.raises(IdentificationError, match="position sample 17 is nan"):
        recording_from_arrays(t, bad, input=u)
    tt = t.copy()
    tt[300:] += 0.002
    with pytest.raises(IdentificationError, match="not uniformly increasing: step 299"):
        recording_from_arrays(tt, x, input=u)
    with pytest.raises(IdentificationError, match="is the position in mm"):
        recording_from_arrays(t, 1e3 * (x + 0.2 * t), input=u)
    with pytest.raises(IdentificationError, match="does not move"):
        recording_from_arrays(t, np.zeros_like(x), input=u)
    rec = recording_from_arrays(t, 1e3 * x, input=u, position_unit="mm")
    assert np.allclose(rec.position, x)


def test_clipped_position_and_saturated_input_are_flagged_and_left_out(pd_run):
    ref, y, u, ctrl = pd_run
    t = np.arange(y.size) / FS
    top = np.quantile(y, 0.97)
    rec = recording_from_arrays(t, np.minimum(y, top), input=np.clip(u, -np.inf, np.quantile(u, 0.98)))
    assert set(rec.flags) == {"position_clipped", "input_saturated"}
    assert 0.9 < rec.valid.mean() < 0.99
    fit = identify_axis(rec, input_gain=K_GAIN, method="inverse").inverse
    assert {"position_clipped", "input_saturated"} <= set(fit.flags)
    check(fit, {"m": 0.08, "c": 0.08})


def test_too_little_excitation_names_the_condition_number():
    n = 1000
    t = np.arange(n) / FS
    ramp = 0.02 * t + 1e-6 * np.random.default_rng(0).normal(size=n)       # constant speed
    with pytest.raises(IdentificationError, match="too little excitation.*condition number"):
        identify_axis(recording_from_arrays(t, ramp, input=np.full(n, 2.0) + 1e-3 * np.sin(t)),
                      method="inverse")


# --- files and the command line ---------------------------------------------------------------

def write_csv(path, t, y, u, ref):
    rows = "\n".join(f"{a:.6f},{b:.9g},{c:.9g},{d:.9g}" for a, b, c, d in zip(t, y, u, ref))
    path.write_text("# axis log\nt,pos,valve,cmd\n" + rows + "\n", encoding="utf-8")
    return path


def test_cli_csv_mat_validation_and_identification_toml(pd_run, tmp_path, capsys):
    ref, y, u, ctrl = pd_run
    t = np.arange(y.size) / FS
    half = y.size // 2
    csv = write_csv(tmp_path / "run.csv", t[:half], y[:half], u[:half], ref[:half])
    mat = tmp_path / "other.mat"
    savemat(mat, {"log": {"t": t[half:] - t[half], "pos": y[half:], "valve": u[half:], "cmd": ref[half:]}})
    cols = "time=t,input=valve,position=pos,reference=cmd"
    rec = read_recording(mat, {"time": "log.t", "position": "log.pos", "input": "log.valve"})
    assert rec.n == y.size - half
    out = tmp_path / "out"
    code = main(["identify", str(csv), "--columns", cols, "--input-gain", str(K_GAIN), "--controller",
                 "pd:256,4,3.3", "--validate", str(csv), "--out", str(out), "--all-legs"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "output error" in text and "validation on" in text
    import tomllib
    axis = tomllib.loads((out / "axis.toml").read_text())
    assert axis["output_error"]["m"]["unit"] == "kg" and axis["output_error"]["m"]["std"] > 0
    assert axis["output_error"]["m"]["value"] == pytest.approx(TRUE["m"], rel=0.05)
    table = load_identification(out / "identification.toml")
    assert table.nominal.m_tl[3, 1] == pytest.approx(axis["output_error"]["m"]["value"])
    assert table.nominal.k_sv[0, 0] == K_GAIN
    assert (out / "axis.png").stat().st_size > 10_000
    bad = tmp_path / "v73.mat"
    bad.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(124, b" ") + b"\x00\x02IM" + bytes(400))
    assert main(["identify", str(bad), "--out", str(out)]) == 2
    assert "v7.3 (HDF5)" in capsys.readouterr().err
    with pytest.raises(ConfigurationError, match="--columns item 'position'"):
        parse_columns("position")
    with pytest.raises(ConfigurationError, match="no position signal"):
        read_recording(csv)                         # the file's own names, not the defaults


def test_campaign_of_twelve_recordings_gives_a_loadable_identification(tmp_path, capsys):
    """12 closed-loop records (legs x directions, one-way ramps so f_c folds into f_0), each
    axis with its own mass; the file loads and carries every leg's m, c per unit gain (least
    squares with the known delay: the output error is tested above)."""
    n = 1000
    t = np.arange(n) / FS
    ctrl = Controller(256.0)
    masses = {}
    for j in range(1, 7):
        for s, d in ((1.0, "expansion"), (-1.0, "retraction")):
            ref = s * 0.02 * t + smooth(n, 3.0, 0.002, 10 * j + (s > 0))
            masses[(j, d)] = 0.8 + 0.05 * j + (0.1 if s < 0 else 0.0)        # m/k (V s^2/m)
            theta = np.array([masses[(j, d)], 22.0, 0.02, 0.5])
            blank = AxisRecording("sim", t, np.zeros(n), None, ref, (), np.ones(n, bool))
            x = simulate(theta, blank, np.zeros(n), input_gain=None, delay=0, controller=ctrl,
                         cutoff_hz=20.0)[0]
            start = int(np.argmax(np.isfinite(x)))      # the simulation starts after the filter's edge
            write_csv(tmp_path / f"leg{j}_{d}.csv", t[:n - start], x[start:], np.zeros(n - start), ref[start:])
    out = tmp_path / "campaign"
    code = main(["identify", "--campaign", str(tmp_path / "leg{leg}_{direction}.csv"), "--columns",
                 "time=t,position=pos,reference=cmd", "--controller", "p:256", "--method", "inverse",
                 "--delay", "0",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    table = load_identification(out / "identification.toml")
    for (j, d), m in masses.items():
        col = ("expansion", "retraction").index(d)
        assert table.nominal.m_tl[j - 1, col] == pytest.approx(m, rel=0.05)
        assert table.nominal.c_tl[j - 1, col] == pytest.approx(22.0, rel=0.05)
    assert np.all(table.nominal.k_sv == 1.0)                      # per unit gain
    assert "one_direction" in table.flags.get((0, "expansion"), ("one_direction",))


@pytest.mark.parametrize("option, value", [("--cutoff", "-1"), ("--input-gain", "nan"), ("--max-delay", "-2"),
                                           ("--design-gain", "0")])
def test_cli_numeric_options_are_typed(option, value, tmp_path, capsys):
    """Refused by argparse (exit 2) with the option named, before any file is read or written."""
    with pytest.raises(SystemExit) as refused:
        main(["identify", str(tmp_path / "missing.csv"), option, value, "--out", str(tmp_path / "o")])
    assert refused.value.code == 2
    assert option in capsys.readouterr().err and not (tmp_path / "o").exists()
