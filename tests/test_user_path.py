"""A rig owner's path: which file kind each command takes, said when given the wrong one;
output folders checked before any work; script outputs never default into the source tree."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stewart_dyn.cli import main as cli_main
from stewart_dyn.core.atomic import writable_folder
from stewart_dyn.core.exceptions import ConfigurationError, InputError
from stewart_dyn.identification import load_identification
from stewart_dyn.identification.store import identification_kind
from stewart_dyn.scenario.loader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "identification" / "results" / "csv" / "example_leg1_expansion.toml"
IDENTIFICATION = ROOT / "identification" / "results" / "table1" / "identification.toml"


def test_the_kinds_of_identification_output_are_told_apart():
    assert identification_kind(tomllib.loads(RECORD.read_text())) == "single-experiment record"
    assert identification_kind(tomllib.loads(IDENTIFICATION.read_text())) == "identification file"
    assert identification_kind(tomllib.loads((ROOT / "src/stewart_dyn/data/paper.toml").read_text())) is None


def test_a_single_experiment_record_is_refused_as_a_model_naming_what_is_expected():
    with pytest.raises(ConfigurationError, match="single-experiment record.*6 cylinders x 2 directions"):
        load_identification(RECORD)
    assert load_identification(IDENTIFICATION, allow_flagged=True).nominal is not None


@pytest.mark.parametrize("path", [RECORD, IDENTIFICATION])
def test_an_identification_output_given_as_scenario_says_where_it_goes(path):
    with pytest.raises(ConfigurationError, match="not a scenario file.*--identification"):
        load_scenario(path)


@pytest.mark.parametrize("path", [RECORD, IDENTIFICATION])
def test_tune_config_with_an_identification_output_is_one_line_naming_the_kind(path, tmp_path, capsys):
    assert cli_main(["tune", "--config", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--identification" in err[0] and "not a [tuning] settings" in err[0]


@pytest.mark.parametrize("command", ["reproduce", "tune", "robustness"])
def test_an_unwritable_out_fails_before_any_work(command, capsys):
    assert cli_main([command, "--out", "/proc/forbidden"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/proc/forbidden" in err[0] and "not a writable folder" in err[0]


def test_writable_folder_creates_and_probes(tmp_path):
    assert writable_folder(tmp_path / "a" / "b").is_dir()
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="--out"):
        writable_folder(tmp_path / "file" / "sub")


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "identification" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module                       # its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[name]
    return module


@pytest.mark.parametrize("name, attribute", [("identify_csv", "DEFAULT_OUT"), ("identify_platform", "DEFAULT_ROOT"),
                                             ("compare_swept_sine", "DEFAULT_OUT"), ("make_example_csv", "DEFAULT")])
def test_script_outputs_default_to_results_of_the_working_directory(name, attribute):
    default = getattr(_script(name), attribute)
    assert not default.is_absolute() and default.parts[0] == "results"   # git-ignored /results/


def _user_scenario(tmp_path: Path, cockpit_kg: float = 120.0) -> Path:
    """A scenario of one's own platform: a URDF beside it (the packaged one with a heavier
    cockpit) named relative to the scenario's folder, and one's own identification gain."""
    packaged = (ROOT / "src" / "stewart_dyn" / "data" / "stewart_platform.urdf").read_text()
    assert packaged.count('<mass value="80"/>') == 1
    (tmp_path / "mine.urdf").write_text(packaged.replace('<mass value="80"/>', f'<mass value="{cockpit_kg:g}"/>'))
    path = tmp_path / "mine.toml"
    path.write_text('[plant]\nurdf = "mine.urdf"\n\n[identification]\nexperiment_hold_gain = 250.0\n')
    return path


def test_a_scenario_names_its_platform_urdf_relative_to_its_folder(tmp_path):
    from stewart_dyn.model.platform import Platform
    from stewart_dyn.tuning.runner import settings_from_scenario
    scenario = load_scenario(_user_scenario(tmp_path))
    assert scenario.plant.urdf_path == str((tmp_path / "mine.urdf").resolve())
    assert load_scenario().plant.urdf_path is None
    assert settings_from_scenario(scenario).urdf == scenario.plant.urdf_path
    packaged, mine = Platform.from_urdf(), Platform.from_urdf(scenario.plant.urdf_path)
    # 40 kg more on the top: the static leg forces grow by 40 g / 6 in sum (J^T f = G)
    extra = mine.inverse_dynamics(mine.home_pose, np.zeros(6), np.zeros(6)).sum() - \
        packaged.inverse_dynamics(packaged.home_pose, np.zeros(6), np.zeros(6)).sum()
    assert extra > 0.0


def test_a_missing_platform_urdf_is_named_at_load(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[plant]\nurdf = "nowhere.urdf"\n')
    with pytest.raises(ConfigurationError, match=r"plant.urdf = 'nowhere.urdf': no such file"):
        load_scenario(path)


@pytest.mark.slow
def test_own_platform_identification_design_ga_robustness(tmp_path):
    """The README's path on one's own platform: identify_platform.py --config -> identification.toml
    -> tune --config --identification (a GA of 1 generation of 2) -> robustness on 2 drawn plants."""
    config = _user_scenario(tmp_path)
    ident = tmp_path / "identification"
    assert _script("identify_platform").main(["--system", "experiment", "--config", str(config), "--out",
                                              str(ident), "--no-plots"]) == 0
    table = load_identification(ident / "identification.toml")
    assert table.nominal.m_tl.min() > 0
    assert cli_main(["tune", "--config", str(config), "--identification", str(ident / "identification.toml"),
                     "--generations", "1", "--population", "2", "--out", str(tmp_path / "tune"), "-q"]) == 0
    tuned = tomllib.loads((tmp_path / "tune" / "tuning.toml").read_text())
    assert tuned["tuning"]["urdf"] == str((tmp_path / "mine.urdf").resolve())
    assert cli_main(["robustness", "--config", str(config), "--identification", str(ident / "identification.toml"),
                     "--plants", "2", "--no-tuning", "--lambda-ga", "20", "--out", str(tmp_path / "rob"), "-q"]) == 0
    assert (tmp_path / "rob" / "robustness.html").is_file()


def test_the_example_recording_is_found_in_a_clone_and_written_outside_one(tmp_path):
    """A notebook copied out of the repository still has its data: the same experiment written
    afresh, which identifies to Table 1's leg-1 expansion row (M_TL 90.8 kg, C_TL 2034.1 N s/m)."""
    from stewart_dyn.identification import identify_recorded, read_recorded_csv
    from stewart_dyn.identification.example import EXAMPLE_CSV, example_csv
    assert example_csv(ROOT / "notebooks", tmp_path / "x.csv") == ROOT / EXAMPLE_CSV
    outside = example_csv(tmp_path, tmp_path / "example.csv")
    assert outside == tmp_path / "example.csv" and outside.is_file()
    result = identify_recorded(read_recorded_csv(outside))
    assert result.physical.m_tl == pytest.approx(90.8, rel=0.02)
    assert result.physical.c_tl == pytest.approx(2034.1, rel=0.03)


def test_the_readme_verdict_block_is_generated_from_the_table_and_only_it(tmp_path):
    from stewart_dyn.studies.readme_summary import END, START, read_verdict, summary_markdown, update_readme
    table = tmp_path / "verdict.csv"
    table.write_text("plant,best on RMS error,best on input activity,best SMC,SMCSPO - best SMC (RMS),"
                     "largest effects on SMCSPO (RMS change)\n"
                     'rig,SMCSPO (0.150 mm),SMCSPO (31 V),"SMC filtered: 0.359 mm, 52 V",'
                     '"-0.209 mm [-0.210, -0.208], beyond the noise spread",stale sensor +0.051 mm; x +0.01 mm\n')
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{START}\nold 9.99 mm\n{END}\noutro\n")
    rows = read_verdict(table)
    text = update_readme(readme, rows).read_text()
    assert text.startswith("intro\n") and text.endswith(f"{END}\noutro\n") and "9.99" not in text
    assert "| rig | SMCSPO (0.150 mm) | SMCSPO (31 V) |" in text
    assert "**rig**: SMCSPO tracks better (SMCSPO - best SMC -0.209 mm" in text and "stale sensor +0.051 mm." in text
    assert update_readme(readme, rows).read_text() == text == text.replace(summary_markdown(rows), summary_markdown(rows))
    readme.write_text("no markers\n")
    with pytest.raises(InputError, match="needs one line"):
        update_readme(readme, rows)


def test_robustness_warnings_of_a_run_are_collected_once_and_others_pass():
    import warnings
    from stewart_dyn.control import RobustnessWarning
    from stewart_dyn.studies import design_warnings
    with pytest.warns(UserWarning, match="unrelated") as passed:
        with design_warnings.collected() as counts:
            for _ in range(3):
                warnings.warn("robust gain K = 5.4 < 48.6", RobustnessWarning, stacklevel=1)
            warnings.warn("GA designs violate", RobustnessWarning, stacklevel=1)
            warnings.warn("unrelated", UserWarning, stacklevel=1)
    assert dict(counts) == {"robust gain K = 5.4 < 48.6": 3, "GA designs violate": 1}
    assert [str(w.message) for w in passed] == ["unrelated"]
    note = design_warnings.note_section(counts)
    assert "robust gain K = 5.4 &lt; 48.6 (3 times)" in note and "GA designs violate (1 time)" in note
    assert design_warnings.note_section(type(counts)()) is None


def test_the_reproduce_path_imports_without_the_optional_packages():
    """``pip install -e .`` alone (no extras) runs reproduce: the CLI and every stage import with
    meshcat, dask/distributed, mujoco, jupytext and pytest unavailable."""
    blocked = ["meshcat", "dask", "distributed", "mujoco", "jupytext", "nbclient", "pytest", "hypothesis"]
    code = ("import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in blocked) +
            "import stewart_dyn.cli, stewart_dyn.studies.reproduce, stewart_dyn.studies.robustness.stage\n"
            "import stewart_dyn.studies.reproduce_report, stewart_dyn.tuning.runner\nprint('ok')")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
