"""The platform notebook (jupytext percent format) runs top to bottom."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "platform_smcspo.py"


def test_platform_notebook_executes():
    ns = runpy.run_path(str(NOTEBOOK))
    err = {k: np.sqrt(np.mean(r.error[0] ** 2)) for k, r in ns["results"].items()}
    assert err["smcspo"] < err["smc"]
