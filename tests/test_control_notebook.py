"""The control notebook (jupytext percent format) runs top to bottom."""

from __future__ import annotations

import runpy
from pathlib import Path

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "control_smcspo.py"


def test_control_notebook_executes():
    ns = runpy.run_path(str(NOTEBOOK))
    assert set(ns["runs"]) == {"SMC", "SMCSPO beta=0", "SMCSPO beta=1"}
    assert ns["fig3"] is not None and ns["fig4"] is not None
