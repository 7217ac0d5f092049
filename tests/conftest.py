"""Shared fixtures: the packaged platform, random states inside its workspace, and
notebooks executed as Jupyter runs them."""

from __future__ import annotations

import os
import re
from pathlib import Path

import matplotlib

# The test process writes figures to files only. The library chooses no backend (issue
# 12); the environment variable is not set, so that notebook kernels keep Jupyter's own.
matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from stewart_dyn.model.platform import Platform  # noqa: E402

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"

try:   # hypothesis ([dev]) profiles of the property tests: HYPOTHESIS_PROFILE=dev (default) | ci | thorough
    from hypothesis import HealthCheck, settings as _hypothesis_settings
except ImportError:     # the property tests skip themselves
    pass
else:
    _COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    _hypothesis_settings.register_profile("dev", max_examples=40, **_COMMON)
    _hypothesis_settings.register_profile("ci", max_examples=25, derandomize=True, print_blob=True, **_COMMON)
    _hypothesis_settings.register_profile("thorough", max_examples=400, **_COMMON)
    _hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

#: Half-ranges of the random poses around home: x, y, z (m), alpha, beta, gamma (rad).
WORKSPACE_HALF_RANGE = np.array([0.15, 0.15, 0.12, 0.15, 0.15, 0.2])


@pytest.fixture(scope="session")
def platform() -> Platform:
    return Platform.from_urdf()


def random_poses(plat: Platform, n: int, seed: int = 0) -> np.ndarray:
    """``n`` poses uniformly around home whose legs all lie inside the stroke."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = plat.home_pose + rng.uniform(-1, 1, size=(2 * n, 6)) * WORKSPACE_HALF_RANGE
        l = plat.inverse_kinematics(q, check=False)
        ok = np.all((l > plat.stroke[:, 0] + 0.01) & (l < plat.stroke[:, 1] - 0.01), axis=1)
        out.extend(q[ok])
    return np.array(out[:n])


def random_states(plat: Platform, n: int, seed: int = 0):
    """Poses in the workspace with rates of about 0.3 m/s and 0.5 rad/s."""
    rng = np.random.default_rng(seed + 1000)
    q = random_poses(plat, n, seed)
    qd = rng.normal(size=(n, 6)) * np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    return q, qd


def execute_notebook(name: str):
    """Execute ``notebooks/<name>`` (jupytext percent) as Jupyter would: a ``python3``
    kernel (the active environment's ipykernel, found by jupyter_client even when no
    kernelspec is installed), the notebook's folder as working directory and the kernel's
    default (inline) matplotlib backend. Returns the executed ``nbformat`` notebook;
    a cell error raises ``nbclient.exceptions.CellExecutionError``."""
    import jupytext
    import nbclient

    path = NOTEBOOKS / name
    nb = jupytext.read(path)
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # Jupyter's inline backend
    env.setdefault("PYDEVD_DISABLE_FILE_VALIDATION", "1")  # the kernel's debugger note on stderr
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute(env=env)
    return nb


def notebook_outputs(nb) -> dict:
    """Counts and texts of an executed notebook's outputs: ``images`` (``image/png``
    outputs), ``errors`` (error outputs), ``figure_texts`` (a figure shown as text only),
    ``warnings`` (the ``...Warning`` categories in stderr streams), ``stderr`` and ``stdout``."""
    images, errors, figure_texts, stderr, stdout = 0, [], [], [], []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            kind = out["output_type"]
            if kind == "error":
                errors.append(f"{out['ename']}: {out['evalue']}")
            elif kind == "stream":
                (stderr if out["name"] == "stderr" else stdout).append(out["text"])
            elif kind in ("display_data", "execute_result"):
                data = out.get("data", {})
                images += "image/png" in data
                if "image/png" not in data and "<Figure size" in data.get("text/plain", ""):
                    figure_texts.append(data["text/plain"])
    warnings = set(re.findall(r"\b(\w+Warning)\b", "".join(stderr + stdout)))
    return {"images": images, "errors": errors, "figure_texts": figure_texts,
            "warnings": warnings, "stderr": "".join(stderr), "stdout": "".join(stdout)}
