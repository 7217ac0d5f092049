"""Bad arguments of the public API, the identification scripts and atomic text outputs
(issue 11, items 3, 4 and 7): each gives a clear project error naming the argument."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from stewart_dyn.model import dynamics as dyn
from stewart_dyn.model import kinematics as kin
from stewart_dyn.core.exceptions import (InputError, KinematicsError, SingularityError, StewartDynError,
                                    WorkspaceError)

ROOT = Path(__file__).resolve().parents[1]
Z6 = np.zeros(6)


def _home(platform):
    return platform.home_pose.copy()


# -- item 3: shapes and non-finite values of every public kinematics/dynamics function ----
#: name -> (callable(platform, *args), names of the array arguments, good arguments)
FUNCTIONS = {
    "inverse_kinematics": (kin.inverse_kinematics, ("pose q",)),
    "jacobian": (kin.jacobian, ("pose q",)),
    "jacobian_dot_times_qd": (kin.jacobian_dot_times_qd, ("pose q", "pose rate qd")),
    "forward_kinematics": (kin.forward_kinematics, ("leg lengths l",)),
    "task_space_dynamics": (dyn.task_space_dynamics, ("pose q", "pose rate qd")),
    "leg_space_dynamics": (dyn.leg_space_dynamics, ("pose q", "pose rate qd")),
    "forward_dynamics": (dyn.forward_dynamics, ("pose q", "pose rate qd", "leg forces")),
    "inverse_dynamics": (dyn.inverse_dynamics, ("pose q", "pose rate qd", "pose acceleration qdd")),
}


def _good_args(platform, name):
    if name == "forward_kinematics":
        return [platform.mid_stroke_lengths.copy()]
    n_args = len(FUNCTIONS[name][1])
    return [_home(platform)] + [np.zeros(6) for _ in range(n_args - 1)]


BAD_SHAPES = {"scalar": 1.0, "five": np.zeros(5), "seven": np.zeros(7), "empty": np.zeros(0),
              "column": np.zeros((6, 1)), "3d": np.zeros((2, 3, 6)), "ragged-5x6": np.zeros((6, 5))}
BAD_VALUES = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf}
CASES = [(f, k, s) for f, (_, names) in FUNCTIONS.items() for k in range(len(names)) for s in BAD_SHAPES]
VALUE_CASES = [(f, k, v) for f, (_, names) in FUNCTIONS.items() for k in range(len(names)) for v in BAD_VALUES]


@pytest.mark.parametrize("name, k, shape", CASES)
def test_a_wrong_shape_names_the_argument_and_the_allowed_shape(platform, name, k, shape):
    fn, names = FUNCTIONS[name]
    args = _good_args(platform, name)
    args[k] = BAD_SHAPES[shape]
    with pytest.raises(InputError, match=rf"{names[k]} must have shape \(6,\) or \(N, 6\)"):
        fn(platform, *args)


@pytest.mark.parametrize("name, k, value", VALUE_CASES)
def test_a_non_finite_entry_names_the_argument_and_index(platform, name, k, value):
    fn, names = FUNCTIONS[name]
    args = _good_args(platform, name)
    args[k] = np.array(args[k], dtype=float)
    args[k][2] = BAD_VALUES[value]
    with pytest.raises(InputError, match=rf"{names[k]} has a non-finite entry at index \[2\]"):
        fn(platform, *args)


BATCHED = [f for f, (_, names) in FUNCTIONS.items() if len(names) > 1]


@pytest.mark.parametrize("name, k", [(f, k) for f in BATCHED for k in range(1, len(FUNCTIONS[f][1]))])
def test_mismatched_batch_lengths_name_both_arguments(platform, name, k):
    fn, names = FUNCTIONS[name]
    args = _good_args(platform, name)
    args[0] = np.tile(args[0], (3, 1))
    args[k] = np.zeros((2, 6))
    with pytest.raises(InputError, match=rf"{names[k]} has shape \(2, 6\), pose q has shape \(3, 6\)"):
        fn(platform, *args)


@pytest.mark.parametrize("name", BATCHED)
def test_one_state_broadcasts_over_a_batch(platform, name):
    fn, _ = FUNCTIONS[name]
    args = _good_args(platform, name)
    one = fn(platform, *args)
    batch = fn(platform, np.tile(args[0], (2, 1)), *args[1:])
    first = one[0] if isinstance(one, tuple) else one
    assert (batch[0] if isinstance(batch, tuple) else batch).shape == (2,) + first.shape


def test_forward_kinematics_q0_batch_mismatch_is_named(platform):
    L = np.tile(platform.mid_stroke_lengths, (3, 1))
    with pytest.raises(InputError, match=r"initial pose q0 has shape \(2, 6\) for 3 leg-length vectors"):
        kin.forward_kinematics(platform, L, q0=np.tile(_home(platform), (2, 1)))
    with pytest.raises(InputError, match=r"initial pose q0 must have shape"):
        kin.forward_kinematics(platform, L, q0=np.zeros(4))


@pytest.mark.parametrize("q0", [np.array([0, 0, 1e300, 0, 0, 0]), np.array([0, 0, 0, 0, 1.5707963267948966, 0]),
                                np.array([0, 0, -1.0, 0, 0, 0]), np.array([1e3, -1e3, 1e3, 40.0, -40.0, 7.0])])
def test_forward_kinematics_from_a_bad_start_is_a_kinematics_error(platform, q0):
    try:
        q = kin.forward_kinematics(platform, platform.mid_stroke_lengths, q0=q0)
    except KinematicsError:
        return
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(kin.inverse_kinematics(platform, q), platform.mid_stroke_lengths, atol=1e-9)


GIMBAL_LOCK = 1.5707963267948966


@pytest.mark.parametrize("name", ["leg_space_dynamics", "forward_dynamics", "inverse_dynamics"])
def test_a_singular_pose_raises_singularity_error(platform, name):
    fn, _ = FUNCTIONS[name]
    args = _good_args(platform, name)
    args[0][4] = GIMBAL_LOCK
    with pytest.raises(SingularityError, match="singular .*at pose q"):
        fn(platform, *args)


def test_singular_solves_never_leak_linalg_error(platform):
    with pytest.raises(SingularityError, match="platform Jacobian is singular at pose"):
        kin.solve(np.zeros((6, 6)), np.ones(6), "the platform Jacobian", _home(platform))


@pytest.mark.parametrize("q", [[0, 0, 1e300, 0, 0, 0], [1e308, 1e308, 1e308, 0, 0, 0],
                               [0, 0, 0, 1e300, -1e300, 1e300]])
@pytest.mark.parametrize("name", ["inverse_kinematics", "jacobian", "jacobian_dot_times_qd",
                                  "task_space_dynamics", "leg_space_dynamics", "forward_dynamics",
                                  "inverse_dynamics"])
def test_huge_poses_give_a_finite_result_or_a_project_error(platform, q, name):
    fn, names = FUNCTIONS[name]
    args = [np.array(q, dtype=float)] + [np.ones(6)] * (len(names) - 1)
    try:
        out = fn(platform, *args)
    except StewartDynError:
        return
    assert all(np.all(np.isfinite(o)) for o in (out if isinstance(out, tuple) else (out,)))


def test_overflowing_leg_lengths_are_input_errors(platform):
    with pytest.raises(InputError, match="inverse kinematics is not finite at pose q"):
        kin.inverse_kinematics(platform, [1e308, 1e308, 1e308, 0, 0, 0])


# -- item 3: the stroke check of inverse kinematics ----------------------------------------
def test_inverse_kinematics_check_names_the_leg_length_and_stroke(platform):
    q = _home(platform)
    q[2] += 5.0                                     # z = 5 m above home: 5 m legs
    assert np.all(kin.inverse_kinematics(platform, q) > platform.stroke[:, 1])   # default: no check
    with pytest.raises(WorkspaceError, match=r"leg1 length [\d.]+ m is outside its stroke \[[\d.]+, [\d.]+\] m"):
        kin.inverse_kinematics(platform, q, check=True)
    with pytest.raises(WorkspaceError, match="outside its stroke"):
        platform.inverse_kinematics(q, check=True)
    q[2] = platform.home_pose[2] - 0.9              # below the stroke
    with pytest.raises(WorkspaceError, match="leg1 length"):
        kin.inverse_kinematics(platform, q, check=True)


def test_inverse_kinematics_check_accepts_the_workspace(platform):
    l = kin.inverse_kinematics(platform, np.tile(_home(platform), (4, 1)), check=True)
    np.testing.assert_allclose(l, np.tile(platform.mid_stroke_lengths, (4, 1)), atol=1e-12)
    np.testing.assert_allclose(platform.inverse_kinematics(_home(platform), check=True),
                               platform.mid_stroke_lengths, atol=1e-12)


def test_a_batch_check_names_the_leg_of_the_first_bad_pose(platform):
    q = np.tile(_home(platform), (3, 1))
    q[1, 0] += 0.8
    with pytest.raises(WorkspaceError, match=r"leg\d length"):
        kin.inverse_kinematics(platform, q, check=True)


# -- item 3: ClosedLoop block / chunk / seed ----------------------------------------------
@pytest.fixture(scope="module")
def loop_parts(platform):
    from stewart_dyn.control.leg_pd import leg_pd_controller
    from stewart_dyn.sim.plant import PlantConfig
    return platform, PlantConfig.simulation(), leg_pd_controller()


@pytest.mark.parametrize("kw, name", [({"block": 0}, "block"), ({"block": -3}, "block"),
                                      ({"block": 2.5}, "block"), ({"block": True}, "block"),
                                      ({"block": "8"}, "block"), ({"chunk": 0}, "chunk"),
                                      ({"chunk": -1}, "chunk"), ({"chunk": 1e9 + 0.5}, "chunk"),
                                      ({"chunk": None}, "chunk")])
def test_closed_loop_block_and_chunk_name_the_range(loop_parts, kw, name):
    from stewart_dyn.sim.simulate import ClosedLoop
    with pytest.raises(InputError, match=rf"ClosedLoop: {name} \(.*\) must be an integer >= 1, got"):
        ClosedLoop(*loop_parts, **kw)


@pytest.fixture(scope="module")
def small_loop(loop_parts):
    from stewart_dyn.sim.simulate import ClosedLoop
    return ClosedLoop(*loop_parts, chunk=10, block=1)


@pytest.mark.parametrize("seed", [-1, -(2**40), 1.5, "0", None, True])
def test_closed_loop_run_seed_must_be_a_non_negative_integer(small_loop, platform, seed):
    from stewart_dyn.model.trajectory import hold
    ref = hold(platform, np.arange(5) * small_loop.config.control_dt)
    with pytest.raises(InputError, match=r"seed must be an integer >= 0 .*got"):
        small_loop.run(ref, seed=seed)


# -- item 4: the identification scripts ---------------------------------------------------
def _script(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, f"identification/{name}", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def _assert_one_line_error(proc, script: str, *fragments: str) -> None:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith(f"{script}: error: ")]
    assert len(errors) == 1, proc.stderr
    for text in fragments:
        assert text in errors[0], errors[0]


def _bad_csvs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    files = {
        "binary": (os.urandom(256) + b"\xff\xfe", "not a UTF-8 text CSV file"),
        "nul-bytes": (b"time_s,command,position_m\n0,\x00\x00,1\n" * 3, "is not a number"),
        "utf16": ("time_s,command,position_m\n0,1,2\n".encode("utf-16"), "not a UTF-8 text CSV"),
        "empty": (b"", "no header line"),
        "header-only": (b"time_s,command,position_m\n", "only 0 samples"),
        "missing-column": (b"time_s,command\n0,1\n", "missing column(s) position_m"),
        "text-value": (b"time_s,command,position_m\n0,abc,1\n", "'abc' is not a number"),
        "nan-value": (b"time_s,command,position_m\n" + b"".join(b"%d,nan,0\n" % k for k in range(40)),
                      "non-finite value"),
    }
    out = {}
    for name, (data, msg) in files.items():
        path = tmp_path / f"{name}.csv"
        path.write_bytes(data)
        out[name] = (path, msg)
    out["directory"] = (tmp_path, "does not exist")
    out["missing"] = (tmp_path / "nope.csv", "does not exist")
    return out


def test_read_recorded_csv_rejects_garbled_files_with_a_project_error(tmp_path):
    from stewart_dyn.identification import read_recorded_csv
    for name, (path, msg) in _bad_csvs(tmp_path).items():
        with pytest.raises(StewartDynError) as info:
            read_recorded_csv(path)
        assert msg in str(info.value), (name, str(info.value))
        assert str(path) in str(info.value), name


@pytest.mark.parametrize("case", ["binary", "nul-bytes", "missing"])
def test_identify_csv_script_prints_one_line_and_exits_2(tmp_path, case):
    path, msg = _bad_csvs(tmp_path)[case]
    proc = _script("identify_csv.py", str(path), "--out", str(tmp_path / "out"))
    _assert_one_line_error(proc, "identify_csv.py", str(path), msg)


def test_identify_csv_script_unwritable_output_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = _script("identify_csv.py", "identification/data/example_leg1_expansion.csv", "--out",
                   str(blocker / "sub"))
    _assert_one_line_error(proc, "identify_csv.py", str(blocker))


@pytest.mark.parametrize("args, fragment", [(("--fs", "-1"), "argument --fs: --fs = -1.0 Hz lies outside the "
                                                              "allowed range (0, 100000] Hz"),
                                            (("--periods", "0"), "--periods = 0 lies outside the allowed range: "
                                                                 "an integer in [2, 1000]"),
                                            (("--n-period", "0"), "--n-period = 0"),
                                            (("--n-period", "255"), "TSP length n must be an even integer"),
                                            (("--noise-mm", "nan"), "--noise-mm = nan mm lies outside")])
def test_identify_platform_script_library_errors_are_one_line(tmp_path, args, fragment):
    proc = _script("identify_platform.py", "--system", "table1", "--no-plots", "--out",
                   str(tmp_path), *args)
    _assert_one_line_error(proc, "identify_platform.py", fragment)


def test_make_example_csv_unwritable_output_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = _script("make_example_csv.py", "--out", str(blocker / "x.csv"))
    _assert_one_line_error(proc, "make_example_csv.py", str(blocker))


def test_compare_swept_sine_zero_runs_is_a_usage_error():
    proc = _script("compare_swept_sine.py", "--runs", "0")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert ("compare_swept_sine.py: error: argument --runs: --runs = 0 lies outside the allowed range: an "
            "integer in [1, inf)") in proc.stderr


def test_script_cli_wrappers_turn_library_errors_into_exit_2(monkeypatch, capsys):
    import importlib.util
    from stewart_dyn.core.exceptions import ConfigurationError
    for name in ("identify_platform", "identify_csv", "make_example_csv", "compare_swept_sine"):
        spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / "identification" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        monkeypatch.setitem(sys.modules, spec.name, mod)
        spec.loader.exec_module(mod)
        for exc in (ConfigurationError("bad field x"), PermissionError(13, "Permission denied", "/x/y")):
            def boom(argv=None, exc=exc):
                raise exc
            monkeypatch.setattr(mod, "main", boom)
            assert mod.cli([]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith(f"{name}.py: error: "), err
        monkeypatch.setattr(mod, "main", lambda argv=None: Path("x"))
        assert mod.cli([]) == 0


# -- item 7: atomic text outputs ----------------------------------------------------------
def _fake_identification():
    fit = SimpleNamespace(omega_n=30.0, zeta=0.3, omega_n_std=0.1, zeta_std=0.01, gain=1.0,
                          rel_residual=0.01, normalized_residual=1.0, mean_coherence=0.99)
    results = {(j, d): SimpleNamespace(fit=fit, physical=None, ok=True, flags=[], not_identified=None)
               for j in range(6) for d in ("expansion", "retraction")}
    return SimpleNamespace(results=results, system="fake")


def _writers(tmp_path):
    from stewart_dyn.control.design import gains_from_lambda
    from stewart_dyn.identification.store import write_identification_toml, write_tables
    from stewart_dyn.model.nominal import NominalModel
    from stewart_dyn.tuning import GenerationRecord, TuningResult, TuningSettings
    gains = gains_from_lambda(20.0, eps_o=0.01, eps_s=2.0, beta=1.0,
                              nominal=NominalModel.uniform(100, 2000, 3000, 2000))
    rec = GenerationRecord(generation=1, evaluations=2, best={"lambda_d": 20.0, "beta": 1.0,
                           "eps_o": 0.0135, "eps_s": 0.5}, best_fitness=0.5, mean_fitness=0.4,
                           failures=0, seconds=0.1, x=[[20.0], [30.0]], f=[0.5, 0.3])
    result = TuningResult(TuningSettings(), dict(rec.best), 0.5, [rec])
    return {
        "Gains.save": (lambda: gains.save(tmp_path / "gains.toml"), ["gains.toml"]),
        "TuningSettings.to_toml": (lambda: TuningSettings().to_toml(tmp_path / "s.toml"), ["s.toml"]),
        "TuningResult.to_toml": (lambda: result.to_toml(tmp_path / "r.toml"), ["r.toml"]),
        "write_identification_toml": (lambda: write_identification_toml({"a": {"b": 1}}, tmp_path / "id.toml"),
                                      ["id.toml"]),
        "write_tables": (lambda: write_tables(_fake_identification(), tmp_path), ["table1.csv", "table1.md"]),
        "export_mjcf": (None, ["model.xml"]),
    }


@pytest.mark.parametrize("writer", ["Gains.save", "TuningSettings.to_toml", "TuningResult.to_toml",
                                    "write_identification_toml", "write_tables", "export_mjcf"])
def test_text_outputs_are_atomic(tmp_path, platform, monkeypatch, writer):
    import stewart_dyn.core.atomic as atomic
    fn, names = _writers(tmp_path)[writer]
    if fn is None:
        from stewart_dyn.model.mjcf import export_mjcf
        fn = lambda: export_mjcf(platform, tmp_path / "model.xml")   # noqa: E731
    fn()                                                              # a complete first write
    first = {n: (tmp_path / n).read_bytes() for n in names}
    assert all(first.values())
    for n in names:
        (tmp_path / n).write_text("OLD")

    def killed(src, dst):
        raise OSError("killed before the rename")
    monkeypatch.setattr(atomic.os, "replace", killed)
    with pytest.raises(OSError, match="killed"):
        fn()
    assert (tmp_path / names[0]).read_text() == "OLD"                 # untouched
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]   # no temporary left
    monkeypatch.undo()
    fn()
    assert {n: (tmp_path / n).read_bytes() for n in names} == first


def test_identify_platform_keeps_the_two_rigs_results_apart():
    """The servo-valve rig's default folder is not the proportional rig's (a run of one
    must never overwrite the other's committed results)."""
    import importlib.util
    path = Path(__file__).resolve().parents[1] / "identification" / "identify_platform.py"
    spec = importlib.util.spec_from_file_location("identify_platform", path)
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = script                  # its dataclasses look their module up
    try:
        spec.loader.exec_module(script)
    finally:
        del sys.modules[spec.name]
    folders = {tuple(argv): script.default_folder(script.parse_args(argv))
               for argv in (["--system", "experiment"], ["--system", "experiment", "--valve", "servo"],
                            ["--system", "simulation"])}
    assert folders == {("--system", "experiment"): "experiment",
                       ("--system", "experiment", "--valve", "servo"): "experiment_servo",
                       ("--system", "simulation"): "simulation"}


# -- issue 27 item 1: the low-level API validated like the CLI ------------------------------
@pytest.mark.parametrize("kw, message", [
    ({"plant_dt": 0.0}, r"PlantConfig.plant_dt = 0.0 s lies outside the allowed range \[1e-06, 0.01\] s"),
    ({"plant_dt": -1e-3}, r"PlantConfig.plant_dt = -0.001 s lies outside"),
    ({"plant_dt": "1e-3"}, r"PlantConfig.plant_dt = '1e-3' must be a real number in \[1e-06, 0.01\] s"),
    ({"control_dt": np.inf}, r"PlantConfig.control_dt = inf s lies outside the allowed range \(0, 1\] s"),
    ({"control_dt": 0.0}, r"PlantConfig.control_dt = 0.0 s lies outside"),
    ({"plant_dt": 0.003}, r"plant_dt \(0.003 s\) must be > 0 and divide control_dt \(0.01 s\)"),
    ({"stroke_margin": -0.01}, r"PlantConfig.stroke_margin = -0.01 m lies outside the allowed range \[0, inf\) m"),
    ({"stroke_margin": np.nan}, r"PlantConfig.stroke_margin = nan m"),
    ({"sensor": 0.02}, r"PlantConfig.sensor must be a SensorModel, got 0.02"),
])
def test_plant_config_names_the_field_value_unit_and_range(kw, message):
    from stewart_dyn.core.exceptions import ConfigurationError
    from stewart_dyn.sim.plant import PlantConfig
    with pytest.raises(ConfigurationError, match=message):
        PlantConfig(**kw)


def test_sensor_model_refuses_an_infinite_noise():
    from stewart_dyn.core.exceptions import ConfigurationError
    from stewart_dyn.sim.sensors import SensorModel
    with pytest.raises(ConfigurationError, match=r"SensorModel.noise_std = inf m lies outside the allowed range "
                                                 r"\[0, 1\] m"):
        SensorModel(noise_std=np.inf)
    assert SensorModel(resolution=1e-6, noise_std=2e-5) == SensorModel(1e-6, 2e-5)


@pytest.mark.parametrize("timestep", [-1, 0, np.nan, np.inf, 2.0, "0.001", None])
def test_mjcf_timestep_is_checked_before_anything_is_written(platform, tmp_path, timestep):
    from stewart_dyn.model.mjcf import export_mjcf
    with pytest.raises(InputError, match=r"MJCF timestep = .* (lies outside the allowed range|must be a real "
                                         r"number in) \(0, 1\] s"):
        export_mjcf(platform, tmp_path / "m.xml", timestep=timestep)
    assert not (tmp_path / "m.xml").exists()
    with pytest.raises(InputError, match=r"MJCF integrator = 'rk4'; allowed: \['Euler', 'RK4'"):
        export_mjcf(platform, tmp_path / "m.xml", integrator="rk4")


def test_build_controller_checks_its_arguments():
    from stewart_dyn.control.controllers import build_controller
    from stewart_dyn.core.exceptions import ConfigurationError
    with pytest.raises(ConfigurationError, match="gains must be a Gains .* got NoneType"):
        build_controller("smc", None)
    with pytest.raises(ConfigurationError, match="predict = 'yes' must be True or False"):
        from stewart_dyn.control.design import Gains
        build_controller("smcspo", Gains(lambda_d=20.0, k1=0.3, k2=6.0, alpha1=0.0, alpha2=0.0, alpha3=2.58,
                                         eps_o=0.005, K=4.0, eps_s=0.2, c=20.0, beta=1.0), predict="yes")


def test_gains_beyond_the_sampling_rule_are_refused_before_they_overflow():
    from stewart_dyn.control.design import gains_from_lambda
    from stewart_dyn.core.exceptions import ConfigurationError
    from stewart_dyn.model.nominal import NominalModel
    nominal = NominalModel.uniform(100.0, 2000.0, 3000.0, 2000.0)
    with pytest.raises(ConfigurationError, match=r"lambda_d \* dt = 1e\+300 rad/s x 0.01 s = 1e\+298 > 0.5"):
        gains_from_lambda(1e300, eps_o=1.0, eps_s=1.0, beta=0.0, nominal=nominal)
    with pytest.raises(ConfigurationError, match=r"'lambda_d' = 1e\+07 rad/s lies outside the allowed range "
                                                 r"\(0, 1e\+06\] rad/s"):
        gains_from_lambda(1e7, eps_o=0.01, eps_s=0.2, beta=1.0, nominal=nominal, sampling_rule=False)


def test_leg_pd_gains_are_checked(platform):
    from stewart_dyn.control.leg_pd import leg_pd_controller
    with pytest.raises(InputError, match=r"entry 12 \(u_max\) = -1.0 V lies outside the allowed range \(0, inf\) V"):
        leg_pd_controller(u_max=-1.0)
    with pytest.raises(StewartDynError, match=r"controller 'leg_pd': params has a non-finite entry at index \[0\]"):
        leg_pd_controller(kp=np.nan)


def test_closed_loop_run_checks_params_pose_and_streams(small_loop, platform):
    from stewart_dyn.control.leg_pd import pd_params
    from stewart_dyn.model.trajectory import hold
    ref = hold(platform, np.arange(5) * small_loop.config.control_dt)
    with pytest.raises(InputError, match=r"controller 'leg_pd' parameter vector params must have shape \(19,\) or "
                                         r"\(N, 19\), got \(5,\)"):
        small_loop.run(ref, params=np.ones(5))
    with pytest.raises(InputError, match=r"entry 12 \(u_max\) = -1.0 V lies outside the allowed range "
                                         r"\(0, inf\) V"):
        small_loop.run(ref, params=pd_params(40.0, 2.0, u_max=-1.0))
    with pytest.raises(InputError, match=r"params has 3 rows for 1 trajectories"):
        small_loop.run(ref, params=np.tile(pd_params(40.0, 2.0), (3, 1)))
    with pytest.raises(InputError, match=r"initial pose q0 must have shape \(6,\) or \(N, 6\), got \(5,\)"):
        small_loop.run(ref, q0=np.zeros(5))
    with pytest.raises(InputError, match=r"initial pose q0 has shape \(2, 6\) for 1 trajectories"):
        small_loop.run(ref, q0=np.tile(platform.home_pose, (2, 1)))
    with pytest.raises(InputError, match=r"streams\[0\] = -1 lies outside the allowed range"):
        small_loop.run(ref, streams=[-1])
    with pytest.raises(InputError, match="reference must be a LegReference, got ndarray"):
        small_loop.run(np.zeros((5, 6)))
    res = small_loop.run(ref, params=pd_params(40.0, 2.0), q0=platform.home_pose)   # the valid call: unchanged
    np.testing.assert_allclose(res.l, small_loop.run(ref).l)


def test_a_singular_initial_pose_is_a_singularity_error(small_loop, platform):
    """A start at the Euler-angle singularity (beta = pi/2) fails in the Jacobian solve as
    SingularityError (or, outside the stroke, as WorkspaceError), never LinAlgError."""
    from stewart_dyn.model.trajectory import hold
    ref = hold(platform, np.arange(5) * small_loop.config.control_dt)
    q = platform.home_pose.copy()
    q[4] = GIMBAL_LOCK
    with pytest.raises(KinematicsError):
        small_loop.run(ref, q0=q)


def test_the_rollout_memory_estimate_covers_the_input_copies(small_loop):
    """rollout_bytes counts the records, the padded input twice (built by concatenation), the
    stacked reference and the noise: at least what run allocates for them."""
    from stewart_dyn.sim.state_layout import INPUT_WIDTH, NOISE_WIDTH
    n, T = 7, 130
    t_pad = T + (-T % small_loop.chunk)
    floor = 8 * (n * t_pad * (small_loop.n_record + 2 * INPUT_WIDTH) + n * T * (INPUT_WIDTH + NOISE_WIDTH))
    assert small_loop.rollout_bytes(n, T) >= floor


def test_available_memory_honours_the_address_space_limit():
    import resource

    from stewart_dyn.core.validate import available_memory
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    free = available_memory()
    assert free is None or free > 0
    limit = 2**33 if hard == resource.RLIM_INFINITY else min(hard, 2**33)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        assert available_memory() <= limit
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_a_negative_smcspo_gain_is_refused_with_its_name_and_unit():
    from stewart_dyn.control.base import PARAM_NAMES
    from stewart_dyn.control.controllers import build_controller
    from stewart_dyn.control.design import gains_from_lambda
    from stewart_dyn.model.nominal import NominalModel
    ctrl = build_controller("smcspo", gains_from_lambda(20.0, eps_o=0.01, eps_s=0.2, beta=1.0,
                                                        nominal=NominalModel.uniform(100.0, 2000.0, 3000.0, 2000.0)))
    p = np.tile(ctrl.params, (4, 1))
    p[3, PARAM_NAMES.index("K")] = -1.0
    with pytest.raises(InputError, match=r"controller 'smcspo' parameter vector params entry 6 \(K\) = -1.0 m/s\^2 "
                                         r"lies outside the allowed range \(0, inf\) m/s\^2"):
        ctrl.checked_params(p, 4)
    p[3, PARAM_NAMES.index("K")] = ctrl.params[PARAM_NAMES.index("K")]
    p[0, PARAM_NAMES.index("beta")] = 0.0                     # beta = 0 (no compensation) is allowed
    assert ctrl.checked_params(p, 4) is not None
