"""The platform notebook runs as a Jupyter notebook (nbclient, python3 kernel) and shows
its figure; SMCSPO tracks better than SMC on the experiment plant."""

from __future__ import annotations

import re

from conftest import execute_notebook, notebook_outputs

N_FIGURES = 1


def test_platform_notebook_executes_and_shows_its_figure():
    out = notebook_outputs(execute_notebook("platform_smcspo.py"))
    assert out["errors"] == []
    assert out["figure_texts"] == [], "a figure shown as text: no inline backend"
    assert out["images"] >= N_FIGURES
    assert out["images"] == N_FIGURES, "a figure shown twice"
    assert out["warnings"] == set(), out["stderr"]  # the default design is robust: no warning
    rms = dict(re.findall(r"^(smc|smcspo)\s+RMS error ([\d.]+) mm", out["stdout"], re.M))
    assert set(rms) == {"smc", "smcspo"}
    assert float(rms["smcspo"]) < float(rms["smc"])
    ratio = float(re.search(r"robustness ratio K eps_o / k1\^2 = ([\d.]+)", out["stdout"]).group(1))
    assert ratio >= 1.0
