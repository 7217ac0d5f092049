"""The options of ``stewart-dyn tune``, importable without the GA, the rollouts or the scenario's
schema (the command line's argument errors); the command runs in :mod:`.command`, whose
:func:`~.command.default_settings` (the packaged scenario's GA) the help shows, loaded only for
``--help``.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any, Callable, NoReturn, Sequence

from ..core.lazy import Deferred
from ..core.validate import int_range

if TYPE_CHECKING:
    from .settings import TuningSettings

DESCRIPTION = "GA tuning of lambda_d (Eqs. 19-20)"
#: The paper's GA scale (Sect. 3.2: "the number of generation is 500"; its population is
#: not given, 40 is the size used in the performance targets).
PAPER_GA = {"generations": 500, "population": 40}


def _defaults_epilog(d: TuningSettings) -> str:
    lo, hi = d.lambda_d
    return ("defaults without --config (the packaged scenario data/paper.toml, i.e. the paper GA of "
            f"`stewart-dyn reproduce`): plant = {d.plant}, lambda_d in [{lo:g}, {hi:g}] rad/s, "
            f"beta = {d.beta:g}, eps_o = {d.eps_o:g} m, eps_s = {d.eps_s:g} m/s, "
            f"population = {d.population}, generations = {d.generations}, seed = {d.seed}, "
            f"design_mode = {d.design_mode}, objective = {d.objective}, reference = "
            f"{d.hold:g} s hold + {d.duration:g} s motion, loop delay = {d.delay.describe()}, "
            f"weight W = {d.weight:g}, nominal model = the Eq. 25 split of the {d.plant} plant. "
            "A --config file with a [tuning] table (fields: see stewart_dyn.tuning.settings) "
            "replaces them; its missing fields take TuningSettings' built-in values. A scenario "
            "file (like reproduce --config) is read as reproduce reads it.")


def _shown(defaults: TuningSettings | None) -> Callable[[str], Any]:
    """The default of a field as the help shows it (a placeholder before the scenario is read)."""
    if defaults is None:
        return lambda name: "the packaged scenario's"
    return lambda name: getattr(defaults, name)


class _HelpWithDefaults(argparse.Action):
    """``--help`` of the parser built without defaults: the help with them (loads the scenario)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: str | Sequence[Any] | None, option_string: str | None = None) -> NoReturn:
        defaults = Deferred("stewart_dyn.tuning.command", "default_settings")()
        full = argparse.ArgumentParser(prog=parser.prog, description=parser.description)
        build_parser(full, defaults).print_help()
        parser.exit()


def build_parser(parser: argparse.ArgumentParser | None = None,
                 defaults: TuningSettings | None = None) -> argparse.ArgumentParser:
    """The arguments of ``stewart-dyn tune`` (added to ``parser`` if given); the help shows every
    default, those of ``defaults``. Without ``defaults`` the parser is built without loading
    the scenario and (unless ``parser`` has its own) its ``--help`` prints the help with
    :func:`~.command.default_settings`, so that only the help pays for the scenario."""
    parser = parser or argparse.ArgumentParser(prog="stewart-dyn tune", description=DESCRIPTION,
                                               add_help=defaults is not None)
    if defaults is not None:
        parser.epilog = _defaults_epilog(defaults)
    elif not parser.add_help:
        parser.add_argument("-h", "--help", action=_HelpWithDefaults, nargs=0, default=argparse.SUPPRESS,
                            help="show this help message and exit")
    shown = _shown(defaults)
    parser.add_argument("--config", default=None, metavar="FILE",
                        help="TOML file with a [tuning] table, or a scenario file "
                             "(default: the packaged scenario, see below)")
    parser.add_argument("--out", default="results", metavar="DIR",
                        help="output folder (default: results)")
    parser.add_argument("--resume", action="store_true",
                        help="continue from the checkpoint DIR/tuning_checkpoint.npz (default: start afresh)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="dask scheduler address, e.g. tcp://host:8786 (default: evaluate locally)")
    parser.add_argument("--generations", type=int_range("--generations", 1), default=None, metavar="N",
                        help=f"number of generations (default: {shown('generations')}, or the --config file's)")
    parser.add_argument("--population", type=int_range("--population", 2), default=None, metavar="N",
                        help=f"population size (default: {shown('population')}, or the --config file's)")
    parser.add_argument("--seed", type=int_range("--seed", 0), default=None, metavar="N",
                        help=f"GA random seed, also the sensor noise of the experiment plant "
                             f"(default: {shown('seed')}, or the --config file's)")
    parser.add_argument("--levels", type=int_range("--levels", 0), default=None, metavar="N",
                        help=f"values per free variable between its bounds, the GA's design grid "
                             f"(0: continuous; a design proposed again is not simulated again; "
                             f"default: {shown('levels')}, or the --config file's)")
    parser.add_argument("--identification", default=None, metavar="FILE",
                        help="identification.toml whose nominal model the GA designs with, e.g. "
                             "results/identification_experiment.toml from reproduce (default: the "
                             "--config file's, else the plant's analytic Eq. 25 split)")
    parser.add_argument("--paper", action="store_true",
                        help=f"the paper's GA scale: {PAPER_GA['generations']} generations of "
                             f"{PAPER_GA['population']} (overridden by --generations/--population)")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress lines or bars; only the final result line "
                             "(errors still go to stderr)")
    return parser
