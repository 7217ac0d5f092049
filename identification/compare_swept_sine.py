"""Signal compression (TSP) vs a plain swept sine with Welch/CSD: accuracy and test duration.

    python identification/compare_swept_sine.py [--runs 50] [--out DIR]

Both methods drive the same asymmetric P-controlled cylinders (Table 1 rows, 100 Hz,
0.02 mm RMS noise, 1 mm peak command on a 15 mm/s ramp) and feed the same 2nd-order fit
(frequency method, band up to 4 omega_n). The swept sine is the H1 estimate S_uy / S_uu of
:func:`scipy.signal.csd` / :func:`scipy.signal.welch` (Hann, 50 % overlap); it is shown
with a textbook setting (linear sweep 0.2-10 Hz, 2.56 s segments) and with the best
setting found for it (logarithmic 0.1-10 Hz, segments of about a third of the record).
For every configuration: bias (mean error) and RMS error over ``--runs`` noise seeds of
omega_n, zeta, M_TL and C_TL, and the experiment duration. Writes ``comparison.md`` and
``comparison.csv``.
"""

from __future__ import annotations

import argparse
import sys
import csv
import time
from pathlib import Path

import numpy as np

from stewart_dyn.core.validate import int_range
from stewart_dyn.identification import ExperimentDesign, identify
from stewart_dyn.identification.swept_sine import identify_swept_sine
from stewart_dyn.identification.testsystems import K_TABLE1, CylinderLoop, table1_parameters

DEFAULT_OUT = Path("results") / "identification" / "comparison"  # in the working directory
RAMP = 0.015
ROWS = ((1, "expansion"), (4, "retraction"))


def tsp_runner(n_periods: int):
    design = ExperimentDesign(n_periods=n_periods)

    def run(system, direction):
        r = identify(system, design.for_direction(direction, RAMP),
                     loop_gain=K_TABLE1[direction])
        return r.fit, r.physical, r.experiment_s
    return f"TSP compression, 1+{n_periods} periods of 2.56 s", run


def sweep_runner(duration: float, sweep: str, f0: float, segment: float):
    def run(system, direction):
        sign = 1.0 if direction == "expansion" else -1.0
        r = identify_swept_sine(system, 100.0, duration, 1e-3, f0_hz=f0, f1_hz=10.0,
                                ramp_rate=sign * RAMP, sweep=sweep, segment_s=segment,
                                loop_gain=K_TABLE1[direction])
        return r.fit, r.physical, r.experiment_s
    return f"swept sine {sweep[:3]} {f0:g}-10 Hz, Welch {segment:g} s segments", run


def configurations():
    yield tsp_runner(6)
    yield tsp_runner(13)
    for duration in (17.92, 35.84, 71.68):
        yield sweep_runner(duration, "linear", 0.2, 2.56)
        yield sweep_runner(duration, "logarithmic", 0.1, 5.12 if duration < 20 else 10.24)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int_range("--runs", 1), default=50)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: {DEFAULT_OUT} in the working directory)")
    args = parser.parse_args(argv)
    rows = []
    for name, run in configurations():
        for leg, direction in ROWS:
            exp, ret = (table1_parameters(leg, d) for d in ("expansion", "retraction"))
            truth = exp if direction == "expansion" else ret
            errors, flagged, t0 = [], 0, time.perf_counter()
            for seed in range(args.runs):
                fit, phys, duration = run(CylinderLoop(exp, ret, noise_rms=2e-5, seed=seed),
                                          direction)
                errors.append([fit.omega_n / truth.omega_n, fit.zeta / truth.zeta,
                               phys.m_tl / truth.mass, phys.c_tl / truth.damping])
                flagged += not fit.ok
            err = 100.0 * (np.array(errors) - 1.0)
            row = {"method": name, "leg": leg, "direction": direction,
                   "experiment_s": duration, "runs": args.runs, "flagged": flagged,
                   "cpu_s_per_run": (time.perf_counter() - t0) / args.runs}
            for k, key in enumerate(("omega_n", "zeta", "m_tl", "c_tl")):
                row[f"{key}_bias_pct"] = float(err[:, k].mean())
                row[f"{key}_rms_pct"] = float(np.sqrt(np.mean(err[:, k] ** 2)))
            rows.append(row)
            print(f"{name:<52s} leg {leg} {direction:<10s} {duration:5.1f} s  RMS err % "
                  + " ".join(f"{row[k + '_rms_pct']:5.2f}"
                             for k in ("omega_n", "zeta", "m_tl", "c_tl")))
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "comparison.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [f"TSP signal compression vs swept sine + Welch/CSD ({args.runs} noise seeds, "
             f"0.02 mm RMS, 100 Hz, 1 mm peak on a 15 mm/s ramp); errors in %, "
             f"bias / RMS", "",
             "| method | cylinder | test (s) | omega_n | zeta | M_TL | C_TL | flagged |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = " | ".join(f"{r[k + '_bias_pct']:+.2f} / {r[k + '_rms_pct']:.2f}"
                           for k in ("omega_n", "zeta", "m_tl", "c_tl"))
        lines.append(f"| {r['method']} | {r['leg']} {r['direction']} | {r['experiment_s']:.1f}"
                     f" | {cells} | {r['flagged']}/{r['runs']} |")
    (args.out / "comparison.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'comparison.md'}")


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` for the command line (:func:`stewart_dyn.cli.run_script`)."""
    from stewart_dyn.cli import run_script
    return run_script(main, "compare_swept_sine.py", argv)


if __name__ == "__main__":
    sys.exit(cli())
