r"""Two-objective tuning of the SMCSPO design: tracking error against input activity.

Beyond the paper: every design :math:`(\lambda_d, \beta, \varepsilon_o,
\varepsilon_s)` (the free variables of a :class:`~.settings.TuningSettings`) is
scored on the Fig. 6 motion, over its ``T`` motion samples (not the hold before ``t = 0``), by

* :math:`J_1` (m), RMS leg tracking error :math:`\sqrt{\sum_k\sum_j(l_j - l_{d,j})^2/6T}`,
* :math:`J_2` (V), mean input total variation per leg :math:`\sum_j\sum_k|u_j(t_{k+1})-u_j(t_k)|/6`.

NSGA-II (pymoo) finds the trade-off, a generation as one batched rollout (as in
:mod:`.tuning`). A failed design (stopped run, gains rejected by Eq. 18, non-finite) gets
:data:`PENALTY` in both, a large finite number (pymoo's crowding turns ``inf`` into ``nan``).

>>> result = pareto_front(TuningSettings(lambda_d=(8.0, 40.0), eps_s=(0.1, 2.0)))  # doctest: +SKIP
>>> plot_pareto(result, "results")          # pareto_front.png / .svg        # doctest: +SKIP
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import LogFormatter, MaxNLocator
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem

from ..core.progress import messages
from ..core.atomic import atomic_savefig
from ..core.exceptions import ConfigurationError
from ..model.nominal import NominalModel
from ..model.platform import Platform
from ..model.trajectory import LegReference
from .fitness import RolloutFitness
from .settings import VARIABLES, TuningSettings

logger = logging.getLogger(__name__)

__all__ = ["PENALTY", "ParetoResult", "evaluate_design", "multi_objective",
           "non_dominated", "objectives_from_rollout", "pareto_front", "plot_pareto"]

#: Both objectives of a failed design (m and V): finite, far above any valid value.
PENALTY = 1e9


def _failed(F: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: the rows of ``F`` at :data:`PENALTY`."""
    return np.asarray((np.asarray(F) >= PENALTY).any(axis=1))


def objectives_from_rollout(error: np.ndarray, u: np.ndarray, motion: np.ndarray,
                            status: np.ndarray) -> np.ndarray:
    """:math:`[J_1, J_2]` of each run, :data:`PENALTY` where it failed.

    Parameters
    ----------
    error, u : ndarray (N, T, 6)
        Leg tracking error :math:`l - l_d` (m) and valve commands (V).
    motion : ndarray (T,) of bool
        The scored (motion) samples.
    status : ndarray (N,)
        Rollout status codes (0 = ran to the end).

    Returns
    -------
    ndarray (N, 2)
        RMS tracking error (m) and mean total variation per leg (V).
    """
    e, v = np.asarray(error, float)[:, motion], np.asarray(u, float)[:, motion]
    with np.errstate(invalid="ignore", over="ignore"):
        F = np.stack([np.sqrt(np.mean(e ** 2, axis=(1, 2))),
                      np.abs(np.diff(v, axis=1)).sum(axis=1).mean(axis=1)], axis=1)
    F[(np.asarray(status) != 0) | ~np.isfinite(F).all(axis=1)] = PENALTY
    return F


def multi_objective(fitness: RolloutFitness, X: np.ndarray) -> np.ndarray:
    """Both objectives of the individuals ``X`` from one batched rollout.

    Parameters
    ----------
    fitness : RolloutFitness
        Plant, nominal model, reference, noise seed and design rules (as the GA's).
    X : ndarray (N, n_free)
        Columns: ``fitness.settings.free_variables`` (SI units); bounds not enforced.

    Returns
    -------
    ndarray (N, 2)
        RMS leg tracking error (m), mean input total variation per leg (V) over the motion;
        :data:`PENALTY` in both for a failed design (e.g. invalid gains).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    F = np.full((len(X), 2), PENALTY)
    # Eq. 18 per individual; ConfigurationError -> not run; robustness reported as the GA does
    gains, valid = fitness.population_gains(X)
    if valid:
        res = fitness.rollout(gains)
        F[valid] = objectives_from_rollout(res.error, res.u, fitness.reference.motion, res.status)
    return F


def evaluate_design(fitness: RolloutFitness, values: Mapping[str, float]) -> tuple[float, float]:
    """``(rms_m, tv_V)`` of one design, scored like a GA individual (alone in its batch).

    ``values``: the free variables of ``fitness.settings`` (lambda_d rad/s, beta -, eps_o m,
    eps_s m/s); a fixed one only with its fixed value. Every design sees the same sensor
    noise (:meth:`~stewart_dyn.tuning.fitness.RolloutFitness.rollout`).

    Raises
    ------
    ConfigurationError
        A free variable missing, or a fixed one given another value.
    """
    settings = fitness.settings
    missing = [n for n in settings.free_variables if n not in values]
    fixed = {n: getattr(settings, n) for n in VARIABLES if n not in settings.free_variables}
    clash = [n for n, v in fixed.items() if n in values and float(values[n]) != v]
    if missing or clash:
        raise ConfigurationError(f"design {dict(values)}: free variables missing {missing}; "
                                 f"fixed ones with another value {clash} (fixed: {fixed})")
    rms, tv = multi_objective(fitness, np.asarray([[values[n] for n in settings.free_variables]], dtype=float))[0]
    return float(rms), float(tv)


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the rows of ``F`` (minimized) no other row dominates, sorted by the first
    objective (equal rows all kept); rows at :data:`PENALTY` (failed) are never on it."""
    F = np.asarray(F, dtype=float)
    ok = np.flatnonzero(~_failed(F))
    G = F[ok]
    weak = (G[:, None, :] <= G[None, :, :]).all(axis=2)           # weak[j, i]: G_j <= G_i
    dominated = (weak & (G[:, None, :] < G[None, :, :]).any(axis=2)).any(axis=0)
    front = ok[~dominated]
    return front[np.lexsort((F[front, 1], F[front, 0]))]


@dataclass(frozen=True)
class ParetoResult:
    """The non-dominated designs of a run and every design it evaluated.

    Attributes
    ----------
    names : tuple of str
        The free variables, the columns of ``X`` and ``X_all``.
    X, F : ndarray (n, n_free), (n, 2)
        The front (non-dominated among all evaluated designs), sorted by RMS error;
        ``F``: RMS tracking error (m), mean input total variation per leg (V).
    X_all, F_all : ndarray (n_eval, n_free), (n_eval, 2)
        Every evaluated design in evaluation order (failed ones at :data:`PENALTY`).
    generation : ndarray (n_eval,)
        Generation (1-based) of each evaluated design.
    settings : TuningSettings
        Plant, reference and fixed variables of the run.
    seconds : float
        Wall time of the GA (s).
    """

    names: tuple[str, ...]
    X: np.ndarray
    F: np.ndarray
    X_all: np.ndarray
    F_all: np.ndarray
    generation: np.ndarray
    settings: TuningSettings
    seconds: float

    @property
    def failures(self) -> int:
        """Number of evaluated designs that failed."""
        return int(np.sum(_failed(self.F_all)))

    def designs(self) -> list[dict[str, float]]:
        """All four design values of each front point (SI units)."""
        return [self.settings.decode(x) for x in self.X]


class _Problem(Problem):
    """Both objectives of a whole population in one :func:`multi_objective` call."""

    def __init__(self, fitness: RolloutFitness) -> None:
        lo, hi = fitness.settings.bounds
        super().__init__(n_var=len(lo), n_obj=2, xl=np.array(lo), xu=np.array(hi))
        self.fitness = fitness

    def _evaluate(self, X: np.ndarray, out: dict, *args: Any, **kwargs: Any) -> None:
        out["F"] = multi_objective(self.fitness, X)


def _progress_line(gen: int, generations: int, F_all: np.ndarray, seconds: float) -> str:
    F = F_all[non_dominated(F_all)]
    span = (f"RMS {1e3 * F[0, 0]:.4g}..{1e3 * F[-1, 0]:.4g} mm, TV {F[-1, 1]:.4g}..{F[0, 1]:.4g} V"
            if len(F) else "no valid design yet")
    return (f"generation {gen}/{generations}: {len(F_all)} evaluated, {len(F)} on the front "
            f"({span}), {int(_failed(F_all).sum())} failed, {seconds:.1f} s")


def pareto_front(settings: TuningSettings, *, platform: Platform | None = None,
                 nominal: NominalModel | None = None, reference: LegReference | None = None,
                 population: int = 16, generations: int = 10, seed: int = 1,
                 progress: Callable[[str], None] | None = None,
                 fitness: RolloutFitness | None = None) -> ParetoResult:
    """NSGA-II over the free variables of ``settings`` on :func:`multi_objective`.

    Parameters
    ----------
    settings : TuningSettings
        Plant, bounds of the free variables, fixed values, reference; its ``seed`` seeds
        the sensor noise, its ``population`` and ``generations`` are not used (see below).
    platform, nominal, reference : optional
        As for :class:`~stewart_dyn.tuning.fitness.RolloutFitness`.
    population, generations, seed : int
        NSGA-II population size, number of generations (one batch each), GA seed.
    progress : callable, optional
        Receives one line per generation; default the module's logger at INFO.
    fitness : RolloutFitness, optional
        A fitness built before for ``settings`` (reuses its compiled rollout).

    Returns
    -------
    ParetoResult
        Its front: the non-dominated designs among all evaluated ones (an archive).
    """
    say = messages(progress, logger)
    if fitness is None:
        fitness = RolloutFitness(settings, platform=platform, nominal=nominal, reference=reference)
    elif fitness.settings != settings:
        raise ConfigurationError("pareto_front: 'fitness' was built for other settings")
    problem = _Problem(fitness)
    algorithm = NSGA2(pop_size=population, eliminate_duplicates=True)
    algorithm.setup(problem, seed=seed)
    rows: list[tuple[np.ndarray, ...]] = []          # (X, F, generation) of each generation
    t0 = time.perf_counter()
    for gen in range(1, generations + 1):
        infill = algorithm.ask()                     # ask, one batch evaluation, tell
        algorithm.evaluator.eval(problem, infill)
        algorithm.tell(infills=infill)
        rows.append((infill.get("X"), infill.get("F"), np.full(len(infill), gen)))
        say(_progress_line(gen, generations, np.concatenate([r[1] for r in rows]), time.perf_counter() - t0))
    X_all, F_all, generation = (np.concatenate(c) for c in zip(*rows))
    front = non_dominated(F_all)
    front = front[np.sort(np.unique(X_all[front], axis=0, return_index=True)[1])]  # re-evaluated
    return ParetoResult(settings.free_variables, X_all[front], F_all[front], X_all, F_all,
                        generation, settings, time.perf_counter() - t0)


def _draw(ax: plt.Axes, result: ParetoResult, marks: dict[str, tuple[float, float]],
          labels: bool) -> Any:
    """The evaluated designs, the front and the marks (with text if ``labels``) on ``ax``
    (mm, V); returns the scatter."""
    ok = ~_failed(result.F_all)
    sc = ax.scatter(1e3 * result.F_all[ok, 0], result.F_all[ok, 1], c=result.generation[ok],
                    cmap="viridis", s=14, alpha=0.35, label=f"evaluated ({int(ok.sum())})")
    ax.plot(1e3 * result.F[:, 0], result.F[:, 1], "o-", color="C3", ms=4, lw=1.5,
            label=f"Pareto front ({len(result.F)})")
    for k, (text, (rms, tv)) in enumerate(marks.items()):
        ax.plot(1e3 * rms, tv, "*", ms=15, color=f"C{(k + 1) % 10}", mec="k", mew=0.6, label=text)
        if labels:     # to the right and above, away from the front's steep branch and the axis label
            ax.annotate(text, (1e3 * rms, tv), textcoords="offset points", xytext=(10, 8 + 4 * k),
                        ha="left", fontsize=8)
    ax.set(xlabel="RMS leg tracking error over the motion (mm)",
           ylabel="mean input total variation per leg (V)")
    ax.grid(alpha=0.3, which="both")
    return sc


def plot_pareto(result: ParetoResult, out_dir: str | Path, name: str = "pareto_front",
                marks: dict[str, tuple[float, float]] | None = None) -> Path:
    """Every evaluated design (faint, by generation), the front (line) and ``marks``
    (label -> ``(rms_m, tv_V)``, e.g. the paper's design by :func:`evaluate_design`) as
    labelled stars, in mm RMS and V: all designs (log TV axis), and zoomed on the front and
    the marks. Writes ``{name}.png`` and ``{name}.svg`` under ``out_dir`` (created if
    missing); returns the PNG path."""
    marks = marks or {}
    fig, (ax_all, ax_zoom) = plt.subplots(1, 2, figsize=(12.5, 4.8), layout="constrained")
    sc = _draw(ax_all, result, marks, labels=False)
    _draw(ax_zoom, result, marks, labels=True)
    ax_all.set(yscale="log", title="all evaluated designs (log TV axis)")
    # log ticks as plain numbers (30, 40, 60, not 3x10^1); minor ones labelled only where a decade is short
    ax_all.yaxis.set_major_formatter(LogFormatter(labelOnlyBase=False))
    ax_all.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(1, 0.4)))
    ax_all.legend(fontsize=8, loc="best")
    pts = np.vstack([result.F, np.reshape(list(marks.values()), (-1, 2))]) * [1e3, 1.0]
    if len(pts):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.12 * np.maximum(hi - lo, 1e-3 * np.abs(hi) + 1e-12)
        ax_zoom.set(xlim=(lo[0] - pad[0], hi[0] + pad[0]), ylim=(lo[1] - pad[1], hi[1] + pad[1]))
    ax_zoom.set(title="zoom on the front and the marks")
    fig.colorbar(sc, ax=ax_zoom, label="generation", ticks=MaxNLocator(integer=True))
    fig.suptitle(f"NSGA-II over ({', '.join(result.names)}): {result.settings.plant} plant, "
                 f"{result.settings.duration:g} s reference, {len(result.F_all)} designs, "
                 f"{result.failures} failed", fontsize=10)
    png = Path(out_dir) / f"{name}.png"
    png.parent.mkdir(parents=True, exist_ok=True)
    atomic_savefig(fig, png, dpi=110)
    atomic_savefig(fig, png.with_suffix(".svg"))
    plt.close(fig)
    return png
