"""Signal-compression identification of a recorded experiment (CSV).

    python identification/identify_csv.py identification/data/example_leg1_expansion.csv
    python identification/identify_csv.py run.csv --n-period 256 --loop-gain 23245 \
        --direction expansion --out results/run

The CSV format (columns ``time_s, command, position_m, ...`` and ``# key = value``
metadata) is documented in :mod:`stewart_dyn.identification.recorded`; options given here
override the metadata. Prints the identified parameters and writes ``<stem>.toml`` (one
direction entry with its fit quality and the test conditions) and ``<stem>.png`` to
``--out`` (default ``results/identification/csv/`` in the working directory, never the source
tree). The ``.toml`` is a single-experiment record: ``tune``, ``robustness`` and ``reproduce``
take an ``identification.toml`` of all 6 cylinders x 2 directions and say so when given this
record (``stewart-dyn identify --campaign`` writes one from recordings). Exit status 1 if the fit
is flagged. For any excitation, friction and offset: ``stewart-dyn identify`` (README, "Identify
your own rig").
Each file is written atomically and ``--out`` is locked for the run (a second run into it is
refused, naming the first); Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

from stewart_dyn.core.outlock import output_lock
from stewart_dyn.core.validate import int_range, positive_float
from stewart_dyn.identification import FitOptions, identify_recorded, read_recorded_csv
from stewart_dyn.identification.plots import plot_result
from stewart_dyn.identification.store import write_identification_toml

#: Where the outputs go without ``--out``: under ``results/`` of the working directory (git-ignored
#: in the repository), never into the source tree.
DEFAULT_OUT = Path("results") / "identification" / "csv"


def main(argv: list[str] | None = None) -> int:
    matplotlib.use("Agg")  # a script: figures go to files
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("csv", type=Path)
    parser.add_argument("--n-period", type=int_range("--n-period", 16, 2**20), default=None, help="TSP period (samples)")
    parser.add_argument("--n-settle", type=int_range("--n-settle", 1, 1000), default=None, help="settling periods")
    parser.add_argument("--loop-gain", type=positive_float("--loop-gain", "N/m"), default=None, help="K = Kp K_SV (N/m)")
    parser.add_argument("--direction", choices=("expansion", "retraction"), default=None)
    parser.add_argument("--method", choices=("frequency", "impulse"), default="frequency")
    parser.add_argument("--loop", choices=("continuous", "sampled"), default="continuous")
    parser.add_argument("--delay", type=int_range("--delay", 0, 1), default=0, help="sensor delay (samples)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: {DEFAULT_OUT} in the working directory)")
    args = parser.parse_args(argv)
    with output_lock(args.out, "identify_csv.py"):   # one run per --out folder
        return _identify(args)


def _identify(args: argparse.Namespace) -> int:
    """:func:`main` after parsing, ``--out`` locked: read, identify, write the TOML and PNG."""
    print(f"reading {args.csv}")
    rec = read_recorded_csv(args.csv)
    print(f"  {rec.time_s.size} samples at {rec.fs:g} Hz, metadata: "
          + ", ".join(f"{k}={v}" for k, v in rec.metadata.items()))
    result = identify_recorded(rec, n_period=args.n_period, n_settle=args.n_settle,
                               loop_gain=args.loop_gain, direction=args.direction,
                               options=FitOptions(method=args.method, loop=args.loop,
                                                  delay=args.delay))
    print(f"  {result.summary()}")
    content = {"source": str(args.csv), "conditions": {"n_period": result.n_period,
                                                       "n_settle": result.n_settle,
                                                       "fs_hz": result.fs,
                                                       "fit_method": args.method,
                                                       "fit_loop": args.loop},
               "metadata": rec.metadata, "result": result.to_record()}
    toml_path = write_identification_toml(content, args.out / f"{args.csv.stem}.toml")
    png = plot_result(result, args.out / f"{args.csv.stem}.png", title=str(args.csv.name))
    print(f"wrote {toml_path}\nwrote {png}")
    return 0 if result.ok else 1


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` for the command line (:func:`stewart_dyn.cli.run_script`)."""
    from stewart_dyn.cli import run_script
    return run_script(main, "identify_csv.py", argv)


if __name__ == "__main__":
    sys.exit(cli())
