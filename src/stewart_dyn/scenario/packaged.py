r"""The packaged scenario ``data/paper.toml`` as read, and the bound of its :math:`\lambda_d`
fields, without the imports of the schema (the command line's help and argument ranges).

:func:`packaged_table` is a table of the packaged file as written there (every field of a
scenario is in it: it is the defaults a user file overrides, :func:`~.loader.load_scenario`
validates it on every load); :data:`LAMBDA_MAX` (rad/s) is the sampling rule
:math:`\lambda_d \le` :data:`~stewart_dyn.control.limits.MAX_LAMBDA_DT` :math:`/ \Delta t` at the
scenario's controller period :data:`CONTROL_DT`.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from ..control.limits import MAX_LAMBDA_DT

#: Controller sample period (s) of both plants: the sampling rule's dt.
CONTROL_DT = 0.01
#: Largest :math:`\lambda_d` (rad/s) of a scenario (50 rad/s).
LAMBDA_MAX = MAX_LAMBDA_DT / CONTROL_DT
#: Number formats of the robustness study's rollouts (``[robustness] precision``): float32 states
#: miss the experiment plant's 5 um accuracy guard (``benchmarks/plant_speed.py``), so not offered.
STUDY_PRECISIONS = ("float64", "mixed")


def default_scenario_path() -> Path:
    """The packaged scenario file, ``stewart_dyn/data/paper.toml``."""
    return Path(str(resources.files("stewart_dyn") / "data" / "paper.toml"))


def packaged_table(name: str) -> dict[str, Any]:
    """The table ``[name]`` of the packaged scenario as written (unvalidated; values in the
    units of its field names)."""
    with open(default_scenario_path(), "rb") as fh:
        return dict(tomllib.load(fh)[name])
