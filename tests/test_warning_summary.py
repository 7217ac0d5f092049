"""``stewart-dyn tune`` and ``robustness`` say their RobustnessWarnings in one line; the
library functions still warn."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

import stewart_dyn.studies.command as study_commands
from stewart_dyn.cli import main
from stewart_dyn.control import RobustnessWarning
from stewart_dyn.control.warning_summary import collected, summary_line
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.tuning import TuningSettings, run_tuning

#: 2 s of the Fig. 6 reference, 4 x 1 GA (as test_cli.FAST): its designs above lambda_d = 20
#: rad/s violate the robustness condition with eps_s = 0.5 m/s.
FAST = TuningSettings(duration=2.0, hold=0.0, population=4, generations=1, seed=3, design_mode="paper")


def _warning_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if "RobustnessWarning" in line or "K >= k1^2/eps_o" in line]


def test_tune_alone_prints_one_summary_line(tmp_path):
    """The real command in a fresh interpreter (Python's own warning display): one note line on
    stderr with the count, its meaning and what to do; stdout keeps its one result line."""
    cfg = tmp_path / "fast.toml"
    FAST.to_toml(cfg)
    proc = subprocess.run([sys.executable, "-m", "stewart_dyn.cli", "tune", "--config", str(cfg),
                           "--out", str(tmp_path / "out"), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.strip().splitlines()) == 1 and proc.stdout.startswith("best lambda_d = ")
    lines = _warning_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("stewart-dyn tune: note: 1 RobustnessWarning: designs with K < k1^2/eps_o")
    assert "widen eps_s or narrow eps_o" in lines[0] and "(eps_o m, eps_s m/s) in [(0.0135, 0.5)]" in lines[0]


def test_robustness_says_many_warnings_in_one_line_also_when_it_fails(monkeypatch, tmp_path, capsys):
    """Five warnings of the study (two distinct) and then a failure: one note line counting them
    and the one error line; nothing else on stderr."""
    def stage(*args, **kwargs):
        for k in range(5):
            warnings.warn(f"design {k % 2} violates K >= k1^2/eps_o", RobustnessWarning, stacklevel=1)
        raise ConfigurationError("stopped by the test")
    monkeypatch.setattr(study_commands, "robustness_stage", stage)      # the runner of robustness
    assert main(["robustness", "--plants", "2", "--no-tuning", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2, err
    assert err[0].startswith("stewart-dyn robustness: note: 5 RobustnessWarnings: ")
    assert "design 0 violates" in err[0] and "design 1 violates" in err[0]
    assert err[1] == "stewart-dyn robustness: error: stopped by the test"


def test_library_calls_still_warn_and_collection_keeps_other_warnings(tmp_path):
    with pytest.warns(RobustnessWarning, match="GA designs violate"):  # no command: a Python warning
        run_tuning(FAST, out_dir=tmp_path)
    with pytest.warns(UserWarning, match="unrelated") as passed:
        with pytest.raises(ValueError):
            with collected() as counts:
                for _ in range(4):
                    warnings.warn("K < k1^2/eps_o", RobustnessWarning, stacklevel=1)
                warnings.warn("unrelated", UserWarning, stacklevel=1)
                raise ValueError("the block fails")
    assert dict(counts) == {"K < k1^2/eps_o": 4}                       # counted although it raised
    assert [str(w.message) for w in passed] == ["unrelated"]
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("default")                               # Python's: once per place
        with collected():
            for _ in range(3):
                warnings.warn("same place", UserWarning, stacklevel=1)
    assert [str(w.message) for w in shown] == ["same place"]
    assert summary_line(counts, "x").startswith("x: note: 4 RobustnessWarnings: ")
    assert summary_line(type(counts)(), "x") is None
    assert summary_line(counts, "x", listed_in="r.html").endswith("(the message is listed in r.html)")
    many = type(counts)({f"m{k}": 5 - k for k in range(5)})
    assert summary_line(many, "x").endswith("(m0; m1; m2; and 2 more distinct)")
    assert summary_line(many, "x", "r.html").endswith("(the 5 distinct messages are listed in r.html)")


@pytest.mark.slow
def test_robustness_alone_prints_one_summary_line(tmp_path):
    """The real command on 2 plants without its GA (about 20 s)."""
    proc = subprocess.run([sys.executable, "-m", "stewart_dyn.cli", "robustness", "--plants", "2", "--no-tuning",
                           "--out", str(tmp_path), "--quiet"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = _warning_lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith("stewart-dyn robustness: note: "), proc.stderr
    assert lines[0].endswith(f"(the message is listed in {tmp_path / 'robustness.html'})"), lines[0]
    assert "robustness condition" in (tmp_path / "robustness.html").read_text()
