r"""GA tuning of the SMCSPO pole :math:`\lambda_d` (Sec. 3.2, Fig. 5, Eqs. 18-20).

Each individual is a design :math:`(\lambda_d[, \beta, \varepsilon_o, \varepsilon_s])`;
Eq. 18 turns it into gains, the closed loop tracks the Fig. 6 reference, and its fitness is
:math:`f = W/(1 + S_e)` with :math:`S_e = \sum_k\sum_j|\hat s_j(t_k)|`
(:mod:`stewart_dyn.tuning.fitness`). pymoo's GA (float random sampling, tournament
selection, SBX crossover, polynomial mutation, duplicate elimination, elitist survival)
*minimizes*, so the objective handed to it is :math:`F = -f`; unlike :math:`1/f` it stays
finite for the failed runs (:math:`f = 0`), which rank last.

Every generation's population is evaluated as one batch (one
:meth:`~stewart_dyn.sim.simulate.ClosedLoop.run`, or chunks on dask workers; designs proposed
again are not simulated again, :mod:`stewart_dyn.tuning.grid`); after the generations that keep
the writes within :data:`CHECKPOINT_SHARE` of the run's time, after the last generation and
when the run is interrupted or fails, the whole GA state (pymoo set-up, counters, population
and the state of its seeded ``numpy.random.Generator``, and the history) is written to a data-only checkpoint (JSON and
float arrays in an ``.npz``, never a pickle) by an atomic write (temporary file +
``os.replace``); on resume the GA is rebuilt by replaying the stored generations
(:mod:`stewart_dyn.tuning.checkpoint`), so a killed run resumed with ``resume=True`` ends
with exactly the result of an uninterrupted one (a SIGKILL loses at most the generations
run since the last write), and a corrupted or foreign checkpoint is a clear error.

>>> result = run_tuning(TuningSettings(generations=4), out_dir="results")   # doctest: +SKIP
>>> write_outputs(result, "results")     # tuning.toml, tuning_convergence.png/.svg  # doctest: +SKIP
"""

from __future__ import annotations

import logging
import time
from contextlib import nullcontext
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import tomli_w
from pymoo.core.problem import Problem

from ..control.stability import BOUND_FRACTION, lambda_upper_bound
from ..core.atomic import atomic_write_text
from ..core.exceptions import ConfigurationError
from ..core.outlock import output_lock
from ..core.progress import messages
from ..core.progress import progress as progress_bar
from ..model.platform import Platform
from ..scenario.sections import Scenario
from .checkpoint import ga_snapshot, read_checkpoint, write_checkpoint
from .convergence import plot_convergence
from .grid import EvaluatedDesigns, new_ga
from .fitness import (
    STATUS,
    DaskFitness,
    Evaluation,
    RolloutFitness,
    fitness_values,
    problem_inputs,
    sliding_error,
    split_population,
)
from .settings import VARIABLES, TuningSettings, plant_config

logger = logging.getLogger(__name__)

__all__ = ["STATUS", "DaskFitness", "Evaluation", "GenerationRecord", "RolloutFitness",
           "TuningResult", "TuningSettings", "fitness_values", "load_checkpoint",
           "plot_convergence", "reproduce_stage", "resume_conflict", "run_tuning", "save_checkpoint",
           "settings_from_scenario", "sliding_error", "split_population", "write_outputs"]

CHECKPOINT_NAME = "tuning_checkpoint.npz"
CHECKPOINT_FORMAT = 1
#: Largest share of the GA's wall time spent writing checkpoints: after a generation the
#: checkpoint is written when the time since the last write is at least
#: :math:`(1/s - 1)` times that write's duration (always after the first and the last generation;
#: an interrupt or an error writes the generations finished since). A checkpoint holds the whole
#: history, so writing it after every generation of a fast GA costs more than the GA (500
#: generations of 40 on a known landscape: 40.0 s with a write per generation, 3.7 s without);
#: a GA whose generations take longer than ten writes still writes after every generation.
CHECKPOINT_SHARE = 0.1

Fitness = Callable[[np.ndarray], np.ndarray]


class _Problem(Problem):
    """The vectorized pymoo problem: ``F = -f`` of the whole population in one call."""
    def __init__(self, settings: TuningSettings, fitness: Fitness | None) -> None:
        lo, hi = settings.bounds
        super().__init__(n_var=len(lo), n_obj=1, xl=np.array(lo), xu=np.array(hi))
        self.fitness = fitness

    def _evaluate(self, X: np.ndarray, out: dict, *args: Any, **kwargs: Any) -> None:
        assert self.fitness is not None     # dropped by pickling only, re-attached on resume
        f = np.asarray(self.fitness(X), dtype=float).reshape(len(X))
        out["F"] = -np.where(np.isfinite(f), f, 0.0)[:, None]

    def __getstate__(self) -> dict:
        return {**self.__dict__, "fitness": None}   # the evaluator is re-attached on resume


@dataclass(frozen=True)
class GenerationRecord:
    """One generation: best design so far (all four variables, SI units) and its fitness,
    the individuals evaluated in it (``x``: free variables, ``f``: Eq. 20), wall time (s)."""

    generation: int
    evaluations: int
    best: dict[str, float]
    best_fitness: float
    mean_fitness: float
    failures: int
    seconds: float
    x: list[list[float]] = field(default_factory=list)
    f: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class TuningResult:
    """Best design, its fitness (Eq. 20) and the per-generation history of a GA run."""
    settings: TuningSettings
    best: dict[str, float]
    best_fitness: float
    history: list[GenerationRecord]

    @property
    def best_sliding_error(self) -> float:
        """:math:`S_e` (m/s, Eq. 19) of the best design, from :math:`f = W/(1+S_e)`."""
        return self.settings.weight / self.best_fitness - 1.0 if self.best_fitness > 0 else float("inf")

    def to_toml(self, path: str | Path) -> Path:
        """Write ``[best]``, ``[tuning]`` (the settings) and ``[[history]]``; returns the path."""
        data = {"best": {**self.best, "fitness": self.best_fitness,
                         "sliding_error": self.best_sliding_error},
                "tuning": self.settings.to_dict(), "history": [asdict(r) for r in self.history]}
        return atomic_write_text(Path(path), tomli_w.dumps(data))

    @classmethod
    def from_toml(cls, path: str | Path) -> "TuningResult":
        """Read a file written by :meth:`to_toml`."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
            best = {n: float(data["best"][n]) for n in VARIABLES}
            history = [GenerationRecord(**r) for r in data.get("history", [])]
            fitness = float(data["best"]["fitness"])
        except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
            raise ConfigurationError(f"cannot read tuning result '{path}': {exc!r}") from None
        settings = TuningSettings.from_dict(data.get("tuning", {}), where=f"{path} [tuning]")
        return cls(settings, best, fitness, history)


# -- checkpoints ---------------------------------------------------------------------
def save_checkpoint(path: str | Path, state: dict) -> Path:
    """Write ``state`` to ``path`` as a data-only ``.npz`` (JSON + float arrays, no pickle)
    atomically (temporary file, fsync, ``os.replace``); layout: :mod:`.checkpoint`."""
    return write_checkpoint(Path(path), state)


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by :func:`run_tuning`; its GA is rebuilt from the data.

    Raises
    ------
    ConfigurationError
        A corrupted, truncated or foreign file (e.g. a pickle, which is never loaded),
        naming the file.
    """
    state = read_checkpoint(path, CHECKPOINT_FORMAT)
    return {**state, "history": [GenerationRecord(**r) for r in state["history"]]}


def resume_conflict(state: dict, settings: TuningSettings, fitness_key: str | None) -> str | None:
    """Why the checkpoint ``state`` cannot continue with ``settings`` and a fitness whose
    fingerprint is ``fitness_key``; ``None`` if it can (only ``generations`` may grow)."""
    saved, now = state["settings"], settings.search_key()
    diff = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
    if diff:
        return "was written for other settings: " + ", ".join(
            f"{k} = {saved.get(k)!r} (now {now.get(k)!r})" for k in diff)
    if state["fitness"] != fitness_key:
        return "was written for another fitness (nominal model, reference or plant differ)"
    if len(state["history"]) > settings.generations:
        return (f"already holds {len(state['history'])} generations; generations = "
                f"{settings.generations} must be >= that")
    return None


# -- the GA --------------------------------------------------------------------------
def _progress_line(rec: GenerationRecord, settings: TuningSettings) -> str:
    extra = "".join(f", {n} = {rec.best[n]:.4g}" for n in settings.free_variables[1:])
    return (f"generation {rec.generation}/{settings.generations}: best lambda_d = "
            f"{rec.best['lambda_d']:.3f} rad/s{extra}, f = {rec.best_fitness:.6g}, "
            f"mean f = {rec.mean_fitness:.4g}, {rec.failures} failed, {rec.seconds:.1f} s")


def run_tuning(settings: TuningSettings, *, out_dir: str | Path | None = None, resume: bool = False,
               fitness: Fitness | None = None,
               progress: Callable[[str], None] | None = None) -> TuningResult:
    r"""Run (or resume) the GA of Sec. 3.2 over the free variables of ``settings``.

    Parameters
    ----------
    settings : TuningSettings
    out_dir : path, optional
        Folder of the default checkpoint (``tuning_checkpoint.npz``) when
        ``settings.checkpoint`` is not set; without either, no checkpoints are written.
    resume : bool
        Continue from the checkpoint if it exists (its search settings and fitness
        fingerprint must equal these; ``generations`` may grow). Without a checkpoint file,
        or without ``resume``, the run starts afresh and replaces the checkpoint.
    fitness : callable, optional
        ``X (N, n_free) -> f (N,)``, one call per generation (its ``fingerprint``
        attribute, if any, is checked on resume); default
        :class:`RolloutFitness` (or :class:`DaskFitness` with ``settings.scheduler``).
    progress : callable, optional
        Receives one line per generation (generation, best design, fitness, time); default
        the module's logger at INFO (:func:`~stewart_dyn.core.progress.messages`). A bar over the
        generations (with ETA) is drawn where the application enables bars
        (:mod:`stewart_dyn.core.progress`; the command line on a terminal, never with ``--quiet``).

    Raises
    ------
    OutputInUseError
        Another process holds the checkpoint's folder (:func:`~stewart_dyn.core.outlock.output_lock`,
        held for the run).
    """
    ckpt = Path(settings.checkpoint) if settings.checkpoint else (
        Path(out_dir) / CHECKPOINT_NAME if out_dir is not None else None)
    if resume and ckpt is None:
        raise ConfigurationError("resume needs a checkpoint: set 'checkpoint' or an output folder")
    owned = fitness is None
    if fitness is None:
        fitness = (DaskFitness(settings, settings.scheduler) if settings.scheduler
                   else RolloutFitness(settings))
    try:
        with output_lock(ckpt.parent, "the GA (stewart_dyn.tuning.run_tuning)") if ckpt else nullcontext():
            return _run(settings, fitness, ckpt, resume, messages(progress, logger), bar=True)
    finally:
        if owned and isinstance(fitness, DaskFitness):
            fitness.close()


def _run(settings: TuningSettings, fitness: Fitness, ckpt: Path | None, resume: bool,
         say: Callable[[str], None], bar: bool = False) -> TuningResult:
    """The generation loop of :func:`run_tuning` (ask, one batch evaluation, tell, checkpoint)."""
    key = getattr(fitness, "fingerprint", None)
    state = load_checkpoint(ckpt) if resume and ckpt is not None and ckpt.exists() else None
    conflict = resume_conflict(state, settings, key) if state is not None else None
    if conflict:
        raise ConfigurationError(f"checkpoint '{ckpt}' {conflict}")
    history: list[GenerationRecord] = [] if state is None else list(state["history"])
    evaluated = EvaluatedDesigns(fitness, ((r.x, r.f) for r in history))
    problem = _Problem(settings, evaluated)
    if state is None:
        algorithm = new_ga(settings.population, settings.levels)
        algorithm.setup(problem, seed=settings.seed)
    else:
        algorithm = state["algorithm"]
        algorithm.problem = problem
        say(f"resumed from {ckpt} after generation {len(history)}")
    snapshot = ga_snapshot(algorithm) if history else None    # the GA after the history's last generation

    def checkpoint() -> None:
        if ckpt is not None:
            save_checkpoint(ckpt, {"format": CHECKPOINT_FORMAT, "settings": settings.search_key(),
                                   "fitness": key, "snapshot": snapshot, "history": history})

    saved_at, saved, write_seconds = time.perf_counter(), len(history), 0.0
    with progress_bar(total=settings.generations, initial=len(history), desc="GA generations",
                      unit="gen", enabled=None if bar else False) as pbar:
        try:
            while len(history) < settings.generations:
                record = _generation(algorithm, problem, settings, len(history) + 1)
                snapshot = ga_snapshot(algorithm)
                history.append(record)
                since = time.perf_counter() - saved_at
                if since >= (1.0 / CHECKPOINT_SHARE - 1.0) * write_seconds or len(history) == settings.generations:
                    t_write = time.perf_counter()
                    checkpoint()
                    saved_at, saved = time.perf_counter(), len(history)
                    write_seconds = saved_at - t_write
                say(_progress_line(history[-1], settings))
                pbar.set_postfix_str(f"lambda_d {history[-1].best['lambda_d']:.2f}, "
                                     f"f {history[-1].best_fitness:.4g}", refresh=False)
                pbar.update(1)
        except BaseException:              # interrupted or failed: keep the finished generations
            if saved < len(history):
                checkpoint()
            raise
    last = history[-1]
    proposed = sum(len(r.f) for r in history)
    say(f"{len(evaluated.known)} distinct designs of {proposed} proposals "
        f"({evaluated.simulated} simulated in this run; "
        f"{f'design grid of {settings.levels} levels per variable' if settings.levels else 'continuous GA'})")
    return TuningResult(settings, dict(last.best), last.best_fitness, history)


def _generation(algorithm: Any, problem: _Problem, settings: TuningSettings, number: int) -> GenerationRecord:
    """One generation of the GA (ask, one batch evaluation, tell) and its record."""
    t0 = time.perf_counter()
    infill = algorithm.ask()
    algorithm.evaluator.eval(problem, infill)
    algorithm.tell(infills=infill)
    f = -infill.get("F")[:, 0]
    opt = algorithm.opt[0]
    return GenerationRecord(
        generation=number, evaluations=int(algorithm.evaluator.n_eval),
        best=settings.decode(opt.X), best_fitness=float(-opt.F[0]),
        mean_fitness=float(f.mean()), failures=int(np.sum(f <= 0.0)),
        seconds=time.perf_counter() - t0, x=infill.get("X").tolist(), f=f.tolist())


# -- outputs -------------------------------------------------------------------------
def write_outputs(result: TuningResult, out_dir: str | Path) -> dict[str, Path]:
    """``tuning.toml`` and the convergence plot (PNG, SVG) under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = plot_convergence(result, out)
    return {"toml": result.to_toml(out / "tuning.toml"), "png": png, "svg": png.with_suffix(".svg")}


def settings_from_scenario(scenario: Scenario, **changes: Any) -> TuningSettings:
    """The GA settings of a scenario (:func:`stewart_dyn.scenario.loader.load_scenario`): ``[tuning]``
    (plant, ``lambda_min``/``lambda_max`` bounds, population, generations, seed,
    design_mode, objective), ``[design]`` (fixed beta, eps_o, eps_s), ``[reference]``
    (duration, hold) and ``[plant]`` (the loop delay); ``changes`` replace fields (validated).

    The GA of ``stewart-dyn reproduce`` and the defaults of ``stewart-dyn tune`` both come
    from here, so the two agree.
    """
    t, d, ref = scenario.tuning, scenario.design, scenario.reference
    values: dict[str, Any] = dict(lambda_d=(float(t.lambda_min), float(t.lambda_max)), beta=d.beta,
                  eps_o=d.eps_o, eps_s=d.eps_s, population=t.population,
                  generations=t.generations, seed=t.seed, duration=float(ref.duration),
                  hold=float(ref.hold), delay_samples=scenario.plant.delay_samples,
                  delay_placement=scenario.plant.delay_placement,
                  computation_delay=scenario.plant.computation_delay,
                  design_mode=t.design_mode, objective=t.objective, plant=t.plant,
                  urdf=scenario.plant.urdf_path)
    return TuningSettings(**(values | changes))


def within_stable_range(settings: TuningSettings, nominal: Any, log: Callable[[str], None] | None = None
                        ) -> TuningSettings:
    r"""``settings`` with the upper bound of :math:`\lambda_d` lowered to the stable range of
    the design being tuned on ``nominal`` with the plant's loop delay
    (:func:`~stewart_dyn.control.stability.lambda_upper_bound`: :data:`BOUND_FRACTION` of the
    spectral-radius limit of the sampled nominal loop), where it lies below the given bound;
    the bounds used are logged. Fixed :math:`\lambda_d` and ``nominal=None`` pass unchanged."""
    if not isinstance(settings.lambda_d, tuple):
        return settings
    if nominal is None:
        nominal = problem_inputs(settings, Platform.from_urdf(settings.urdf))[0]
    delay = settings.delay
    lo, hi = settings.lambda_d
    bound = lambda_upper_bound(settings.design_mode, nominal, plant_config(settings.plant).control_dt,
                               delay.loop_samples + delay.computation)
    upper = min(hi, bound)
    messages(log, logger)(f"  lambda_d bounds [{lo:g}, {upper:.1f}] rad/s: the {settings.design_mode} design's "
                          f"stable limit with the loop delay x {BOUND_FRACTION:g} = {bound:.1f} rad/s "
                          f"(scenario bound {hi:g})")
    if upper >= hi or upper <= lo:
        return settings
    return settings.with_changes(lambda_d=(lo, upper))


def reproduce_stage(platform: Any, nominal: Any, scenario: Scenario, reference: Any, out: str | Path,
                    log: Callable[[str], None] | None = None, *, design_mode: str | None = None,
                    objective: str | None = None) -> TuningResult:
    """The tuning stage of ``stewart-dyn reproduce``: the scenario's ``[tuning]`` (GA) and
    ``[design]`` (fixed eps_o, eps_s, beta) tables, the given nominal model and reference,
    outputs and checkpoint under ``out`` (a compatible checkpoint is resumed).
    ``design_mode`` and ``objective`` default to ``[tuning]``'s."""
    t = scenario.tuning
    settings = settings_from_scenario(scenario, duration=float(reference.t[-1]),
                                      hold=reference.hold_duration,
                                      design_mode=design_mode or t.design_mode,
                                      objective=objective or t.objective)
    settings = within_stable_range(settings, nominal, log)
    fitness = RolloutFitness(settings, platform=platform, nominal=nominal, reference=reference)
    ckpt = Path(out) / CHECKPOINT_NAME
    conflict = (resume_conflict(load_checkpoint(ckpt), settings, fitness.fingerprint)
                if ckpt.exists() else None)
    if conflict:
        messages(log, logger)(f"checkpoint {ckpt} {conflict}: starting afresh")
    result = run_tuning(settings, out_dir=out, resume=not conflict, fitness=fitness, progress=log)
    write_outputs(result, out)
    return result
