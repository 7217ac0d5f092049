"""A table of distinct bad inputs across the loaders, the API and the CLI: each gives the
project's exception (or exit 2 with one line) whose message names the problem, never a
traceback, a crash or a half-written file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stewart_dyn.core.exceptions import StewartDynError

ROOT = Path(__file__).resolve().parents[1]
URDF = (ROOT / "urdf" / "stewart_platform.urdf").read_text()

#: [design] ... [tuning] fields of a scenario file -> a fragment of the expected message.
SCENARIOS = [
    ("[design]\nlambda_d = -20", r"design.lambda_d = -20.0 lies outside the allowed range \(0, 50\] rad/s"),
    ("[design]\nlambda_d = 60", r"design.lambda_d = 60.0 lies outside"),
    ("[design]\nlambda_d = nan", r"design.lambda_d = nan lies outside"),
    ("[design]\nlambda_d = inf", r"design.lambda_d = inf lies outside"),
    ("[design]\neps_o = 0", r"design.eps_o = 0.0 lies outside"),
    ("[design]\neps_s = -1", r"design.eps_s = -1.0 lies outside"),
    ("[design]\nbeta = -0.5", r"design.beta = -0.5 lies outside"),
    ("[design]\nmode = 'fast'", r"design.mode = 'fast'; allowed: \['compensated', 'paper'\]"),
    ("[design]\nlambda_d = 'twenty'", r"design.lambda_d = 'twenty' must be float"),
    ("[design]\nbeta = true", r"design.beta = True must be float"),
    ("[design]\nlambda = 20", r"unknown field design.lambda"),
    ("[gains]\nk = 1", r"unknown table \[gains\]"),
    ("design = 3", r"\[design\] must be a table"),
    ("[reference]\nduration = 0", r"reference.duration = 0.0 lies outside the allowed range \(0, 600\] s"),
    ("[reference]\nheave = -0.01", r"reference.heave = -0.01 lies outside"),
    ("[reference]\nroll_hz = 0", r"reference.roll_hz = 0.0 lies outside"),
    ("[reference]\nhold = -1", r"reference.hold = -1.0 lies outside"),
    ("[reference]\nramp = 0", r"reference.ramp = 0.0 lies outside"),
    ("[identification]\nkp = 0", r"identification.kp = 0.0 lies outside"),
    ("[identification]\namplitude_mm = -1", r"identification.amplitude_mm = -1.0 lies outside"),
    ("[identification]\ndelay_samples = 3", r"identification.delay_samples = 3; allowed: \[0, 1\]"),
    ("[plant]\ndelay_samples = 5", r"plant.delay_samples = 5; allowed"),
    ("[plant]\ndelay_placement = 'sensor'", r"plant.delay_placement = 'sensor'; allowed: \['none', 'command'"),
    ("[plant]\ncomputation_delay = 0.95", r"plant.computation_delay = 0.95 lies outside the allowed range \[0, 0.9\]"),
    ("[plant]\ncomputation_delay = 0.3",
     r"computation_delay = 0.3: LoopDelay.computation = 0.3: the computation delay 0.003 s must be a multiple "
     r"of the plant's integration step plant_dt \(0.005 s\)"),
    ("[plant]\ndelay_placement = 'none'\ncomputation_delay = 0.5", r"needs a delay placement"),
    ("[tuning]\npopulation = 0", r"tuning.population = 0 lies outside the allowed range \[2, 10000\]"),
    ("[tuning]\ngenerations = 0", r"tuning.generations = 0 lies outside"),
    ("[tuning]\nseed = -1", r"tuning.seed = -1 lies outside"),
    ("[tuning]\nplant = 'real'", r"tuning.plant = 'real'; allowed"),
    ("[tuning]\nobjective = 'speed'", r"tuning.objective = 'speed'; allowed"),
    ("[tuning]\nlambda_min = 45.0\nlambda_max = 30.0", r"tuning.lambda_min = 45.0 must be below tuning.lambda_max"),
    ("[tuning]\nlambda_max = 15.0", r"design.lambda_d = 20.0 must lie within the GA's"),
    ("[pareto]\neps_o_min = 0.05", r"pareto.eps_o_min = 0.05 must be below pareto.eps_o_max"),
    ("[pareto]\npopulation = 2", r"pareto.population = 2 lies outside"),
    ("[design\nlambda_d = 1", r"not valid TOML"),
]


@pytest.mark.parametrize("body, pattern", SCENARIOS)
def test_bad_scenario_files(tmp_path, body, pattern):
    from stewart_dyn.scenario.loader import load_scenario
    path = tmp_path / "bad.toml"
    path.write_text(body + "\n")
    with pytest.raises(StewartDynError, match=pattern) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def _urdf_with(old: str, new: str) -> str:
    assert old in URDF
    return URDF.replace(old, new, 1)


URDFS = [
    (lambda: _urdf_with('<mass value="', '<mass value="-'), r"mass"),
    (lambda: _urdf_with('<mass value="', '<mass value="nan'), r"mass|finite|number"),
    (lambda: _urdf_with('ixx="', 'ixx="-1'), r"inertia|ixx"),
    (lambda: _urdf_with('<origin xyz="', '<origin xyz="1 2'), r"xyz|number"),
    (lambda: URDF[: len(URDF) // 2], r"URDF|XML|parse"),
    (lambda: "not xml at all", r"URDF|XML|parse"),
]


@pytest.mark.parametrize("case", range(len(URDFS)))
def test_bad_urdf_files(tmp_path, case):
    from stewart_dyn import Platform
    text, pattern = URDFS[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text())
    with pytest.raises(StewartDynError, match=pattern):
        Platform.from_urdf(path)


TUNING = [
    ("[tuning]\nlambda_d = [5.0, 60.0]", r"'lambda_d' = \(5.0, 60.0\) lies outside"),
    ("[tuning]\nhold = -1.0", r"'hold' = -1.0 lies outside"),
    ("[tuning]\ndelay_samples = 5", r"'delay_samples' = 5 must be an integer in \[0, 4\]"),
    ("[tuning]\ndelay_placement = 'late'", r"'delay_placement' = 'late'.*LoopDelay.placement must be one of"),
    ("[tuning]\ndesign_mode = 'magic'", r"'design_mode' = 'magic'; allowed"),
    ("[tuning]\nobjective = 'speed'", r"'objective' = 'speed'; allowed"),
    ("[tuning]\nweight = 0.0", r"'weight' = 0.0 lies outside"),
    ("[other]\nx = 1", r"no \[tuning\] table"),
]


@pytest.mark.parametrize("body, pattern", TUNING)
def test_bad_tuning_settings(tmp_path, body, pattern):
    from stewart_dyn.tuning import TuningSettings
    path = tmp_path / "bad.toml"
    path.write_text(body + "\n")
    with pytest.raises(StewartDynError, match=pattern):
        TuningSettings.from_toml(path)


def test_bad_gains_and_recorded_files(tmp_path):
    from stewart_dyn.control.design import Gains
    from stewart_dyn.identification import load_identification
    from stewart_dyn.identification.recorded import read_recorded_csv
    cases = [
        (lambda p: p.write_text("[gains]\nk1 = 1\n"), Gains.load, r"missing table \[nominal\]|unknown|missing"),
        (lambda p: p.write_bytes(b"\x00\x01\x02 garbage"), Gains.load, r"cannot read gains file"),
        (lambda p: p.write_bytes(b"\x00\xff\x00binary"), read_recorded_csv, r"."),
        (lambda p: p.write_text("time_s,command_m\n0,0\n"), read_recorded_csv, r"."),
        (lambda p: p.write_text("[conditions]\nx = 1\n"), load_identification, r"."),
        (lambda p: None, load_identification, r"."),
    ]
    for k, (make, loader, pattern) in enumerate(cases):
        path = tmp_path / f"bad{k}.dat"
        make(path)
        with pytest.raises(StewartDynError, match=pattern):
            loader(path)


def test_bad_checkpoints_are_clear_errors_and_never_run_code(tmp_path):
    import pickle
    from stewart_dyn.tuning import load_checkpoint
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))
    for k, data in enumerate((pickle.dumps(Evil()), b"PK\x03\x04 truncated", b"")):
        path = tmp_path / f"ckpt{k}.npz"
        path.write_bytes(data)
        with pytest.raises(StewartDynError, match="cannot read tuning checkpoint"):
            load_checkpoint(path)
    assert not marker.exists()


CLI = [
    (["reproduce", "--config", "/nonexistent/scenario.toml"], "scenario file not found"),
    (["tune", "--scheduler", "not a url"], "scheduler"),
    (["tune", "--config", "/nonexistent.toml"], "cannot read"),
    (["split", "--format", "xml"], "invalid choice"),
    (["view", "--poses", "/nonexistent/poses.csv"], "poses"),
]


@pytest.mark.parametrize("argv, fragment", CLI)
def test_cli_user_errors_exit_2_with_one_line(argv, fragment, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "stewart_dyn.cli", *argv], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and fragment in proc.stderr
    assert not any(tmp_path.iterdir())                          # nothing half-written


def test_rollout_arguments(platform):
    from stewart_dyn.control.leg_pd import leg_pd_controller
    from stewart_dyn.sim.loop_delay import LoopDelay
    from stewart_dyn.sim.plant import PlantConfig
    from stewart_dyn.sim.sensors import SensorModel
    from stewart_dyn.sim.simulate import ClosedLoop
    from stewart_dyn.model.trajectory import LegReference
    with pytest.raises(StewartDynError, match="control_dt"):
        ClosedLoop(platform, PlantConfig.simulation(control_dt=0.02), leg_pd_controller())
    with pytest.raises(StewartDynError, match="plant_dt"):
        PlantConfig.simulation(plant_dt=0.003)
    with pytest.raises(StewartDynError, match=r"LoopDelay.samples must be an integer in \[0, 4\], got 9"):
        PlantConfig.simulation(delay=LoopDelay("command", 9))
    with pytest.raises(StewartDynError, match=r"LoopDelay.computation must be a fraction .* \[0, 1\), got 1.0"):
        LoopDelay("reading", 1, 1.0)
    with pytest.raises(StewartDynError, match=r"multiple of the multirate step multibody_dt \(0.001 s\)"):
        PlantConfig.experiment(delay=LoopDelay("command", 1, 0.25))
    with pytest.raises(StewartDynError, match="PlantConfig.delay must be a LoopDelay, got 1"):
        PlantConfig.simulation(delay=1)
    with pytest.raises(StewartDynError, match="noise_std"):
        SensorModel(noise_std=-1.0)
    with pytest.raises(StewartDynError, match="shape"):
        LegReference(np.arange(3) * 0.01, np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 5)))
    with pytest.raises(StewartDynError, match="non-finite"):
        LegReference(np.arange(3) * 0.01, np.full((3, 6), np.nan), np.zeros((3, 6)), np.zeros((3, 6)))
