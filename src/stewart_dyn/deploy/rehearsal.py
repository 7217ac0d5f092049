r"""A rehearsal's evidence: the rig's and the controller's records against the offline loop.

:func:`offline_run` is the compiled closed loop (:class:`~stewart_dyn.sim.simulate.ClosedLoop`)
of the same design, reference and noise stream the rig uses (seed ``seed``, stream 0);
:func:`agreement` compares, period by period over the reference, the rig's readings
:math:`y_k` and true leg lengths :math:`l_k` and the controller's commands :math:`u_k` (its
log) with it: the largest differences (m, m, V), the number of periods that differ at all,
and the first such period (a period the controller computed no command for differs).
:func:`read_log` reads the controller's CSV log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.exceptions import InputError
from ..sim.simulate import ClosedLoop, RolloutResult
from .design import DeployedDesign


def offline_run(design: DeployedDesign, seed: int = 1) -> RolloutResult:
    """The design's closed loop offline on its plant and reference, noise ``(seed, 0)``."""
    loop = ClosedLoop(design.platform, design.plant, design.controller, lanes=1, threads=1)
    return loop.run(design.reference, seed=seed)


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """The controller's log as columns by name (``y`` and ``u`` as ``(T, 6)``)."""
    path = Path(path)
    try:
        header = path.read_text(encoding="ascii").split("\n", 1)[0].split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the controller log {str(path)!r}: {exc}") from None
    cols = {name: data[:, i] for i, name in enumerate(header)}
    cols["y"] = np.stack([cols[f"y{j}"] for j in range(1, 7)], axis=1)
    cols["u"] = np.stack([cols[f"u{j}"] for j in range(1, 7)], axis=1)
    return cols


def commands_by_period(log: dict[str, np.ndarray], periods: int, initial_seq: int = 1) -> np.ndarray:
    """The controller's fresh commands ``(periods, 6)`` placed at the period of the reading they
    answer (reading ``initial_seq + 1 + k`` is :math:`y_k`); NaN where it computed none."""
    u = np.full((periods, 6), np.nan)
    fresh = log["fresh"] == 1
    index = log["reading_seq"][fresh].astype(int) - initial_seq - 1
    keep = (index >= 0) & (index < periods)
    u[index[keep]] = log["u"][fresh][keep]
    return u


@dataclass(frozen=True)
class Agreement:
    """Largest differences to the offline loop over ``periods`` periods: readings ``dy``
    (m), true leg lengths ``dl`` (m), commands ``du`` (V); ``differing``: periods where any
    of them differs; ``first``: the first such period (-1: none)."""

    periods: int
    dy: float
    dl: float
    du: float
    differing: int
    first: int

    @property
    def bitwise(self) -> bool:
        return self.differing == 0


def agreement(offline: RolloutResult, y: np.ndarray, l: np.ndarray, u: np.ndarray) -> Agreement:
    """Compare the rig's ``y``, ``l`` and the controller's commands ``u`` (each ``(T, 6)``, one
    row per reference period, :func:`commands_by_period`; a NaN row differs) with ``offline``
    (module docstring)."""
    n = min(len(y), len(l), len(u), offline.y.shape[1])
    if n == 0:
        raise InputError("no period to compare: the rig or the controller recorded nothing")
    d = [np.abs(a[:n] - b[0, :n]) for a, b in ((y, offline.y), (l, offline.l), (u, offline.u))]
    differs = np.any(np.concatenate(d, axis=1) != 0, axis=1)
    first = int(np.argmax(differs)) if differs.any() else -1
    dy, dl, du = (float(np.nanmax(v, initial=0.0)) for v in d)
    return Agreement(n, dy, dl, du, int(differs.sum()), first)
