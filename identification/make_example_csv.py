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

from stewart_dyn.identification import ExperimentDesign, write_recorded_csv
from stewart_dyn.identification.testsystems import (K_TABLE1, TABLE1_KP, CylinderLoop,
                                                    table1_parameters)

#: Without ``--out``: under ``results/`` of the working directory; the committed example
#: ``identification/data/example_leg1_expansion.csv`` is refreshed only with an explicit ``--out``.
DEFAULT = Path("results") / "identification" / "data" / "example_leg1_expansion.csv"


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT,
                        help=f"output CSV (default: {DEFAULT} in the working directory)")
    parser.add_argument("--seed", type=int, default=2002)
    args = parser.parse_args(argv)
    design = ExperimentDesign().for_direction("expansion", 0.015)
    system = CylinderLoop(table1_parameters(1, "expansion"), table1_parameters(1, "retraction"),
                          fs=design.fs, noise_rms=2e-5, seed=args.seed)
    u = design.command()
    y = system(u)
    meta = {"description": "Table 1 leg 1, 2nd-order P loop, 0.02 mm RMS noise (synthetic)",
            "fs_hz": design.fs, "n_period": design.n_period, "n_settle": design.n_settle,
            "direction": "expansion", "loop_gain_n_per_m": K_TABLE1["expansion"],
            "kp_v_per_m": TABLE1_KP, "true_m_tl_kg": 90.8, "true_c_tl_n_s_m": 2034.1}
    path = write_recorded_csv(args.out, design.time(), u, y, meta,
                              extra={"valve_v": TABLE1_KP * (u - y)})
    print(f"wrote {path} ({u.size} samples, {design.duration_s:.1f} s)")
    return path


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` for the command line (:func:`stewart_dyn.cli.run_script`)."""
    from stewart_dyn.cli import run_script
    return run_script(main, "make_example_csv.py", argv)


if __name__ == "__main__":
    sys.exit(cli())
