"""The ``stewart-dyn`` command line.

Every sub-command reports a user error (bad file, bad value, unreachable scheduler, a file
it cannot write) as one line ``stewart-dyn <command>: error: ...`` on stderr and exit
status 2, without a traceback. ``reproduce`` and ``tune`` take ``--quiet`` (no progress
lines or bars, only the final result line) and ``--seed``; ``info`` and ``split`` take
``--format text|csv|json`` (csv and json on stdout, units in the field names).
"""

from __future__ import annotations

import argparse
import sys
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

# Light modules only (no Pinocchio, CasADi, scipy, matplotlib): each command's runner is a
# Deferred, imported when the command runs, so --help and argument errors start fast.
from .core.exceptions import InputError, StewartDynError, error_text
from .core.interrupts import exit_status, signal_name, terminate_as_interrupt
from .core.lazy import Deferred
from .core.progress import log_to_stdout
from .core.validate import int_range, positive_float
from .deploy.arguments import add_commands as add_deploy_commands
from .identification.arguments import add_identify_arguments, add_identify_payload
from .model.limits import MAX_TIMESTEP
from .scenario.packaged import LAMBDA_MAX, STUDY_PRECISIONS, packaged_table
from .tuning.arguments import build_parser as tune_parser
from .viz.arguments import add_view_arguments

FORMATS = ("text", "csv", "json")
#: Where ``stewart-dyn export-mjcf`` writes without an explicit path (beside the other outputs).
DEFAULT_MJCF = Path("results") / "stewart_platform.xml"


def package_version() -> str:
    """The installed version of the ``stewart-dyn`` distribution."""
    try:
        return version("stewart-dyn")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown (not installed)"


def _cmd_view(args: argparse.Namespace) -> int:
    try:
        from .viz.viewer import load_poses, run_view  # optional: the viewer needs meshcat ([viz])
    except ImportError as exc:
        print(f"stewart-dyn view needs meshcat: pip install 'stewart-dyn[viz]' ({exc})", file=sys.stderr)
        return 2
    if getattr(args, "poses", None):             # a file numpy cannot read is the user's error
        try:
            load_poses(args.poses)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            if isinstance(exc, StewartDynError):
                raise
            raise InputError(f"cannot read pose file {args.poses}: {exc}") from None
    return run_view(args)


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks (the defaults are written into each help)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stewart-dyn", formatter_class=_Formatter,
        description="Modelling, identification and SMCSPO control of hydraulic Stewart platforms.",
        epilog="Each command has its own --help. A user error exits with status 2 and one line\n"
               "'stewart-dyn COMMAND: error: ...' on stderr. reproduce and tune take --quiet and\n"
               "--seed; info and split take --format text|csv|json (csv, json on stdout).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    urdf_help = "URDF file (default: the packaged model)"
    info = sub.add_parser("info", help="print the platform model summary")
    info.add_argument("--urdf", default=None, help=urdf_help)
    info.add_argument("--format", choices=FORMATS, default="text",
                      help="text: the summary (default); csv: the per-leg table; json: everything; "
                           "units in the field names")
    info.set_defaults(func=Deferred("stewart_dyn.model.command", "run_info"))
    rp = sub.add_parser("reproduce", help="identify -> tune -> evaluate -> report (the paper)")
    rp.add_argument("--out", default="results", metavar="DIR", help="output folder (default: results)")
    rp.add_argument("--config", default=None, metavar="FILE",
                    help="TOML scenario overriding the packaged paper.toml (default: paper.toml alone)")
    rp.add_argument("--skip-tuning", action="store_true", help="do not run the GA (default: run it)")
    rp.add_argument("--all-figures", action="store_true", help="also the identification figures of legs 2-6 "
                    "and the test signal (default: leg 1's, those the report shows)")
    rp.add_argument("--seed", type=int_range("--seed", 0), default=None, metavar="N",
                    help="override the scenario's [tuning] seed (GA and sensor noise; default: the "
                         "scenario's, 1 in paper.toml)")
    rp.add_argument("-q", "--quiet", action="store_true",
                    help="no progress lines or bars; only the report path at the end "
                         "(errors still go to stderr)")
    rp.set_defaults(func=Deferred("stewart_dyn.studies.command", "run_reproduce"))
    vw = sub.add_parser("view", help="live meshcat viewer of the platform (optionally a motion); "
                        "serves on 127.0.0.1 unless --host is given")
    add_view_arguments(vw)                       # without meshcat: the command explains itself when run
    vw.set_defaults(func=_cmd_view)
    sub.add_parser("tune", help="GA tuning of lambda_d (Eqs. 19-20), defaults = the GA of "
                   "reproduce; see stewart-dyn tune --help", add_help=False)
    _add_robustness(sub)
    add_identify_payload(sub)
    idf = sub.add_parser("identify", help="identify one position-controlled axis from its recordings (CSV, .mat)")
    add_identify_arguments(idf)
    idf.set_defaults(func=Deferred("stewart_dyn.identification.axis_command", "run_identify"))
    sp = sub.add_parser("split", help="print the Eq. 25 nominal split as a Table 1-like table")
    sp.add_argument("--urdf", default=None, help=urdf_help)
    sp.add_argument("--gain", type=positive_float("--gain", "V/m"), default=None, metavar="KP",
                    help="P gain of the loop (V/m) (default: the identification gain, 256)")
    sp.add_argument("--format", choices=FORMATS, default="text",
                    help="text: the markdown table (default); csv or json: one record per cylinder "
                         "and direction, units in the field names")
    sp.set_defaults(func=Deferred("stewart_dyn.model.command", "run_split"))
    mj = sub.add_parser("export-mjcf", help=f"write the platform as MuJoCo MJCF (default {DEFAULT_MJCF})")
    mj.add_argument("output", nargs="?", default=str(DEFAULT_MJCF),
                    help=f"output file, folders created (default: {DEFAULT_MJCF}, beside the other "
                         "outputs of reproduce and tune)")
    mj.add_argument("--urdf", default=None, help=urdf_help)
    mj.add_argument("--timestep", type=positive_float("--timestep", "s", high=MAX_TIMESTEP), default=1e-3,
                    metavar="S", help=f"MuJoCo time step (s), in (0, {MAX_TIMESTEP:g}] (default: 0.001)")
    mj.set_defaults(func=Deferred("stewart_dyn.model.command", "run_export_mjcf"))
    add_deploy_commands(sub)
    return parser


def _add_robustness(sub) -> None:
    """The arguments of ``stewart-dyn robustness`` (defaults: the packaged scenario's [robustness])."""
    r = SimpleNamespace(**packaged_table("robustness"))
    rb = sub.add_parser("robustness", formatter_class=_Formatter,
                        help="Monte Carlo: SMC vs SMCSPO over drawn experiment plants",
                        description="Draws experiment plants from the tolerances of data/robustness.toml (valve "
                                    "spread, valve lap, null bias, hysteresis, friction, leakage, supply pressure, pump flow, "
                                    "payload) and nominal-model errors, tunes SMCSPO robustly (GA on a quantile of "
                                    "S_e over plants) and runs SMC / SMCSPO on every plant, on the Fig. 6 motion and "
                                    "with a payload step and leg-force pulse. Writes DIR/figures, DIR/tables, "
                                    "DIR/robustness.html, DIR/robust_tuning/ and DIR/nominal_tuning/ (the same GA on the "
                                    "nominal plant).",
                        epilog=f"Defaults: the scenario's [robustness] table (packaged: {r.plants} plants, seed {r.seed}, "
                               f"failure above {r.failure_rms_mm:g} mm RMS or {r.failure_peak_mm:g} mm peak, robust GA of "
                               f"{r.tuning_generations} generations of {r.tuning_population} on {r.tuning_plants} plants at "
                               f"the {r.quantile:g} quantile); the nominal-plant GA's lambda_d from results/tuning.toml "
                               "when present, else the scenario's [design] lambda_d.")
    rb.add_argument("--config", default=None, metavar="FILE", help="scenario TOML (default: the packaged paper.toml)")
    rb.add_argument("--identification", default=None, metavar="FILE",
                    help="identification.toml of the experiment plant the controllers are designed with, "
                         "e.g. results/identification_experiment.toml from reproduce (default: the "
                         "analytic Eq. 25 split of the valve's equivalent cylinder)")
    rb.add_argument("--spread", default=None, metavar="FILE",
                    help="tolerance TOML overriding data/robustness.toml (default: the packaged one)")
    rb.add_argument("--plants", type=int_range("--plants", 1), default=None, metavar="N",
                    help=f"number of drawn plants (default: [robustness] plants, {r.plants})")
    rb.add_argument("--seed", type=int_range("--seed", 0), default=None, metavar="N",
                    help=f"plant seed (default: [robustness] seed, {r.seed})")
    rb.add_argument("--out", default=str(Path("results") / "robustness"), metavar="DIR",
                    help="output folder (default: results/robustness)")
    rb.add_argument("--resume", action="store_true",
                    help="continue from DIR's checkpoints (study and robust GA; default: start afresh)")
    rb.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="dask scheduler, e.g. tcp://127.0.0.1:8786 (default: run locally)")
    rb.add_argument("--lambda-ga", type=positive_float("--lambda-ga", "rad/s", high=LAMBDA_MAX), default=None, metavar="RAD_S",
                    help="the nominal-plant GA's lambda_d (default: results/tuning.toml, else [design] lambda_d)")
    rb.add_argument("--failure-rms", type=positive_float("--failure-rms", "mm"), default=None, metavar="MM",
                    help=f"RMS error counted as failure (default: [robustness] failure_rms_mm, {r.failure_rms_mm:g})")
    rb.add_argument("--failure-peak", type=positive_float("--failure-peak", "mm"), default=None, metavar="MM",
                    help=f"peak error counted as failure (default: [robustness] failure_peak_mm, {r.failure_peak_mm:g})")
    rb.add_argument("--no-tuning", action="store_true", help="skip the robust GA (default: run it)")
    rb.add_argument("--precision", choices=STUDY_PRECISIONS, default=None,
                    help=f"number format of the study's rollouts (default: [robustness] precision, {r.precision})")
    rb.add_argument("-q", "--quiet", action="store_true", help="no progress lines or bars; only the result lines")
    rb.set_defaults(func=Deferred("stewart_dyn.studies.command", "run_robustness"))


#: The commands that write an output folder (``--out``, locked for their run:
#: :mod:`stewart_dyn.core.outlock`) and how to continue one that was interrupted.
CONTINUE = {"reproduce": "run it again (the GA resumes from its checkpoint)",
            "tune": "run it again with --resume", "robustness": "run it again with --resume",
            "identify": "run it again"}


def interrupted(prog: str, exc: KeyboardInterrupt, how: str = "run it again") -> int:
    """Report a command ended by ``SIGINT``/``SIGTERM`` (:mod:`stewart_dyn.core.interrupts`) on
    stderr, saying how to continue; returns the exit status, 128 + the signal number."""
    print(f"{prog}: interrupted by {signal_name(exc)}; every file it wrote is complete (written "
          f"atomically), none half-written; {how} to continue", file=sys.stderr)
    return exit_status(exc)


def run_script(main_fn: Callable[[list[str] | None], int | None], prog: str,
               argv: list[str] | None = None) -> int:
    """``main_fn(argv)`` for a command-line script: a library error (or a file that cannot
    be read or written) is one line ``prog: error: ...`` on stderr and exit code 2; an
    interruption (``SIGINT``, ``SIGTERM``) one line and 128 + the signal number
    (:func:`interrupted`); the package's progress messages go to stdout
    (:func:`~stewart_dyn.core.progress.log_to_stdout`)."""
    try:
        with terminate_as_interrupt(), log_to_stdout():
            code = main_fn(argv)
    except KeyboardInterrupt as exc:
        return interrupted(prog, exc)
    except (StewartDynError, OSError) as exc:
        print(f"{prog}: error: {error_text(exc)}", file=sys.stderr)
        return 2
    return code if isinstance(code, int) else 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv else ""
    try:
        with terminate_as_interrupt():
            return _dispatch(argv)
    except KeyboardInterrupt as exc:
        return interrupted(f"stewart-dyn {command}", exc, CONTINUE.get(command, "run it again"))


def _dispatch(argv: list[str]) -> int:
    """Parse ``argv`` and run its command; the commands of :data:`CONTINUE` lock their output
    folder once their arguments are checked (a bad argument writes nothing)."""
    if argv[:1] == ["tune"]:           # the tuning package owns its arguments (and locks its --out)
        tune_args = tune_parser().parse_args(argv[1:])
        _files_only()
        return Deferred("stewart_dyn.tuning.command", "run")(tune_args)
    args = build_parser().parse_args(argv)
    _files_only()
    try:
        return args.func(args)
    except (StewartDynError, OSError) as exc:     # user errors: bad input, unwritable output
        print(f"stewart-dyn {args.command}: error: {error_text(exc)}", file=sys.stderr)
        return 2


def _files_only() -> None:
    """matplotlib's Agg backend (an entry point: files only, no display), once the arguments are
    parsed: ``--help`` and an argument error do not import matplotlib."""
    import matplotlib  # optional dependency in library code; imported where a command runs
    matplotlib.use("Agg")


if __name__ == "__main__":
    sys.exit(main())
