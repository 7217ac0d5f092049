"""The control notebook runs as a Jupyter notebook (nbclient, python3 kernel) and shows
its figures: Fig. 3, Fig. 4 and the single-cylinder runs."""

from __future__ import annotations

from conftest import execute_notebook, notebook_outputs

N_FIGURES = 3


def test_control_notebook_executes_and_shows_its_figures():
    out = notebook_outputs(execute_notebook("control_smcspo.py"))
    assert out["errors"] == []
    assert out["figure_texts"] == [], "a figure shown as text: no inline backend"
    assert out["images"] >= N_FIGURES
    assert out["images"] == N_FIGURES, "a figure shown twice"
    assert out["warnings"] == set(), out["stderr"]
    for label in ("SMC ", "SMCSPO beta=0", "SMCSPO beta=1"):
        assert label in out["stdout"]
