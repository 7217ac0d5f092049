"""``stewart-dyn tune``: the command line of the GA (:mod:`.runner`).

The defaults are the GA of ``stewart-dyn reproduce`` (the packaged scenario's ``[tuning]``);
``--config`` takes a ``[tuning]`` settings file or a scenario file, ``--paper`` the paper's
scale (500 generations of 40), ``--resume`` continues from the checkpoint, ``--scheduler``
evaluates on a dask cluster. A user error is one line on stderr and exit status 2. The run's
robustness-condition warnings are one line on stderr
(:func:`~stewart_dyn.control.warning_summary.summary_line`), not one per design.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

from ..control.warning_summary import collected, print_summary
from ..core.atomic import writable_folder
from ..core.exceptions import ConfigurationError, StewartDynError, error_text
from ..core.outlock import output_lock
from ..core.progress import log_to_stdout
from ..identification.store import identification_kind
from ..scenario.loader import load_scenario
from . import runner
from .arguments import PAPER_GA, build_parser
from .fitness import DaskFitness
from .settings import TuningSettings

#: Tables and ``[tuning]`` fields that mark a scenario file (``reproduce --config``)
#: rather than a ``[tuning]`` settings file.
_SCENARIO_TABLES = {"design", "identification", "reference", "plant", "pareto"}
_SCENARIO_FIELDS = {"lambda_min", "lambda_max", "enabled", "project_ga"}


def default_settings() -> TuningSettings:
    """``stewart-dyn tune`` without ``--config``: the GA of ``stewart-dyn reproduce``, from
    the packaged scenario ``data/paper.toml`` (:func:`settings_from_scenario`)."""
    return runner.settings_from_scenario(load_scenario())


def settings_from_file(path: str | Path) -> TuningSettings:
    """The settings of ``--config``: a ``[tuning]`` settings file
    (:meth:`TuningSettings.from_toml`, e.g. a ``tuning.toml`` result), or a scenario file as
    ``stewart-dyn reproduce --config`` takes (packaged defaults + its tables, its GA the packaged
    scenario's unless it has a ``[tuning]`` table); a file with neither is a ConfigurationError,
    never the defaults in silence."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return TuningSettings.from_toml(path)          # raises its ConfigurationError
    kind = identification_kind(data)
    if kind is not None:
        raise ConfigurationError(f"--config {path} is {'an' if kind[0] in 'aeiou' else 'a'} {kind}, not a "
                                 "[tuning] settings or scenario file: an identification.toml goes to "
                                 "--identification")
    table = data.get("tuning")
    if set(data) & _SCENARIO_TABLES or (isinstance(table, dict) and set(table) & _SCENARIO_FIELDS):
        return runner.settings_from_scenario(load_scenario(path))   # a scenario: its [tuning] or the packaged GA
    if table is None:
        raise ConfigurationError(f"{path}: no [tuning] table and no scenario table (tables: {sorted(data)}): "
                                 f"stewart-dyn tune reads its GA settings from [tuning] or from a scenario "
                                 f"({', '.join(sorted(_SCENARIO_TABLES | {'tuning'}))})")
    return TuningSettings.from_toml(path)


def _dask_fitness(settings: TuningSettings, scheduler: str) -> DaskFitness:
    """:class:`DaskFitness` on ``scheduler`` (``settings.scheduler``); a malformed address is a
    user error."""
    try:
        return DaskFitness(settings, scheduler)
    except ValueError as exc:
        raise ConfigurationError(f"scheduler {settings.scheduler!r} is not a dask scheduler "
                                 f"address such as tcp://host:8786 ({exc})") from None


def main(argv: list[str] | None = None) -> int:
    """``stewart-dyn tune``: run the GA, write ``tuning.toml`` and the convergence plot."""
    return run(build_parser().parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """:func:`main` on parsed arguments (:func:`~.arguments.build_parser`)."""
    with log_to_stdout(args.quiet):
        try:
            with collected() as violations:
                code, error = _tune(args)
        finally:
            print_summary(violations, "stewart-dyn tune")
        if error:                                  # the error is the last line, after the note
            print(error, file=sys.stderr)
        return code


def _tune(args: argparse.Namespace) -> tuple[int, str | None]:
    """:func:`main` after parsing, inside its reporting context, ``--out`` locked for the run
    (:mod:`stewart_dyn.core.outlock`: a second run into the folder is refused, naming the first);
    returns the exit status and the error line of a user error."""
    fitness = None
    try:
        settings = settings_from_file(args.config) if args.config else default_settings()
        changes = dict(PAPER_GA) if args.paper else {}
        changes |= {k: getattr(args, k) for k in ("generations", "population", "seed", "levels", "scheduler",
                                                         "identification")
                    if getattr(args, k) is not None}
        settings = runner.within_stable_range(settings.with_changes(**changes), None)
        fitness = _dask_fitness(settings, settings.scheduler) if settings.scheduler else None
        writable_folder(args.out, "--out")          # after the arguments (and the scheduler), before any work
        with output_lock(args.out, "stewart-dyn tune"):   # one run per --out folder, the GA and its outputs
            result = runner.run_tuning(settings, out_dir=args.out, resume=args.resume, fitness=fitness)
            paths = runner.write_outputs(result, args.out)
    except (StewartDynError, OSError) as exc:      # user errors: bad input, an unwritable or full --out
        return 2, f"stewart-dyn tune: error: {error_text(exc)}"
    finally:
        if isinstance(fitness, DaskFitness):
            fitness.close()
    best = ", ".join(f"{n} = {result.best[n]:.6g}" for n in settings.free_variables)
    print(f"best {best}: f = {result.best_fitness:.6g} (S_e = {result.best_sliding_error:.6g} m/s); "
          f"wrote {paths['toml']}, {paths['png']}")
    return 0, None


if __name__ == "__main__":
    sys.exit(main())
