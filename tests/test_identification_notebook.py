"""The identification walk-through runs as a Jupyter notebook (nbclient, python3 kernel)
and shows its figures: the test signal, the two fits on the simulation plant and the fit
of the CSV record."""

from __future__ import annotations

import re

from conftest import execute_notebook, notebook_outputs

N_FIGURES = 4


def test_identification_notebook_executes_and_shows_its_figures():
    out = notebook_outputs(execute_notebook("identification_walkthrough.py"))
    assert out["errors"] == []
    assert out["figure_texts"] == [], "a figure shown as text: no inline backend"
    assert out["images"] >= N_FIGURES
    assert out["images"] == N_FIGURES, "a figure shown twice"
    assert out["warnings"] == set(), out["stderr"]
    assert "leg 1 expansion: paper Table 1" in out["stdout"]
    assert "leg 1 retraction: paper Table 1" in out["stdout"]
    # the CSV record has the paper's leg-1 expansion loop: identified within 2 %
    diff = re.search(r"identified / paper - 1 \(%\)\s+(.+)$", out["stdout"], re.M).group(1)
    assert all(abs(float(v)) < 2.0 for v in diff.split())


def test_identify_your_rig_notebook_runs_from_its_own_recording():
    """Recording made in the notebook (no repository path), identified, validated, designed."""
    out = notebook_outputs(execute_notebook("identify_your_rig.py"))
    assert out["errors"] == []
    assert out["images"] == 1 and out["figure_texts"] == []
    assert out["warnings"] == set(), out["stderr"]
    assert "exit status 0" in out["stdout"]
    diffs = [float(v) for v in re.findall(r"difference ([+-][\d.]+) %", out["stdout"])]
    assert len(diffs) == 2 and abs(diffs[0]) < 8.0 and abs(diffs[1]) < 8.0      # m, c: as the test
    assert "SMCSPO at lambda_d = 20 rad/s: alpha3 =" in out["stdout"]
