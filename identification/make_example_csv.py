"""Generate the example recorded experiment ``identification/data/example_leg1_expansion.csv``.

A P-controlled cylinder with Table 1's leg-1 rows (expansion: M_TL = 90.8 kg,
C_TL = 2034.1 N s/m, K = 23245 N/m; the retraction row applies if the rod ever reverses)
is driven by the default TSP experiment on a 15 mm/s ramp, sampled at 100 Hz with
0.02 mm RMS position noise. The file follows the format of
:mod:`stewart_dyn.identification.recorded` and carries its metadata, plus an extra
``valve_v`` column (the P controller's output, Kp (r - y)) that the reader keeps but
identification does not use.

    python identification/make_example_csv.py [--out PATH] [--seed N]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stewart_dyn.core.validate import int_range
from stewart_dyn.identification.example import write_example_recording

#: Without ``--out``: under ``results/`` of the working directory; the committed example
#: ``identification/data/example_leg1_expansion.csv`` is refreshed only with an explicit ``--out``.
DEFAULT = Path("results") / "identification" / "data" / "example_leg1_expansion.csv"


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT,
                        help=f"output CSV (default: {DEFAULT} in the working directory)")
    parser.add_argument("--seed", type=int_range("--seed", 0), default=2002)
    args = parser.parse_args(argv)
    path = write_example_recording(args.out, seed=args.seed)
    print(f"wrote {path}")
    return path


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` for the command line (:func:`stewart_dyn.cli.run_script`)."""
    from stewart_dyn.cli import run_script
    return run_script(main, "make_example_csv.py", argv)


if __name__ == "__main__":
    sys.exit(cli())
