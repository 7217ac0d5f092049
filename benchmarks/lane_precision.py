"""Float64, float32 and mixed SIMD lanes side by side: time per trajectory, interleaved.

    python benchmarks/lane_precision.py [--trajectories 32] [--seconds 2] [--repeats 15] [--threads 2]

The closed-loop PD rows of ``benchmarks/plant_speed.py`` (same controller, references,
plants at their default steps; and the drawn experiment plant of the Monte-Carlo study,
``PlantConfig.spread`` with the packaged tolerances, a different drawn plant in every
trajectory) for each lane format and width of
:data:`stewart_dyn.sim.simd.LANES_BY_PRECISION` (float64 x4 and x8, float32 x8 and x16,
mixed x8 and x16), timed in one process, interleaved, ``--repeats`` rounds: microseconds
of wall time and of CPU time (all threads of the process: less sensitive to other
processes on a loaded machine than wall time) per simulated millisecond per trajectory,
and the ratio to float64 x4 (the default) from the min and the median of the rounds.
Accuracy: ``benchmarks/plant_speed.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from plant_speed import check_closed_loop, closed_loop, closed_loop_reference

from stewart_dyn import Platform
from stewart_dyn.sim.compiled import cpu_model
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.studies.robustness.spread import PlantSpread

#: (format, lanes) of the rows; the first is the baseline.
FORMATS = (("float64", 4), ("float64", 8), ("float32", 8), ("float32", 16), ("mixed", 8), ("mixed", 16))


def timed_rounds(rows: dict, repeats: int) -> dict[str, np.ndarray]:
    """``{name: array (repeats, 2)}`` of (wall, CPU) seconds, every row in turn each round."""
    out: dict[str, list] = {name: [] for name in rows}
    for _ in range(repeats):
        for name, fn in rows.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            out[name].append((time.perf_counter() - w0, time.process_time() - c0))
    return {k: np.array(v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trajectories", type=int, default=32, help="batch size (a multiple of 16: no padding)")
    ap.add_argument("--seconds", type=float, default=2.0, help="closed-loop trajectory length (s)")
    ap.add_argument("--repeats", type=int, default=15, help="interleaved rounds")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    plat = Platform.from_urdf()
    ref = closed_loop_reference(plat, args.trajectories, args.seconds)
    rows = {}
    spread = PlantSpread.from_toml()
    drawn = dataclasses.replace(PlantConfig.experiment(), spread=spread)
    parameters = spread.draw(args.trajectories, 13, hydraulics=drawn.hydraulics, platform=plat).parameters
    for name, config in (("simulation", PlantConfig.simulation()), ("experiment", PlantConfig.experiment()),
                         ("drawn experiment", drawn)):
        kw = {"plant_parameters": parameters} if config.spread is not None else {}
        for precision, lanes in FORMATS:
            loop = closed_loop(plat, config, args.threads, lanes, precision)
            rows[(name, precision, lanes)] = lambda lp=loop, kw=kw: check_closed_loop(lp.run(ref, **kw))
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start; "
          f"{args.threads} threads, {args.trajectories} trajectories of {args.seconds:g} s, "
          f"{args.repeats} interleaved rounds")
    times = timed_rounds(rows, args.repeats)
    sim_ms = args.trajectories * args.seconds * 1e3
    print(f"\n{'closed loop (PD), default step':40s} {'wall us/ms':>17s} {'CPU us/ms':>17s} | "
          f"{'speed-up vs float64 x4 (wall min, median; CPU min, median)':s}")
    for (kind, precision, lanes), t in times.items():
        us = t / sim_ms * 1e6
        base = times[(kind, *FORMATS[0])] / sim_ms * 1e6
        ratio = [base[:, j].min() / us[:, j].min() if m == 0 else np.median(base[:, j]) / np.median(us[:, j])
                 for j in (0, 1) for m in (0, 1)]
        print(f"{kind + ' plant, ' + precision + f' x{lanes}':40s} {us[:, 0].min():8.3f} {np.median(us[:, 0]):8.3f} "
              f"{us[:, 1].min():8.3f} {np.median(us[:, 1]):8.3f} | " + "  ".join(f"{r:5.2f}" for r in ratio))
    print(f"(load average {os.getloadavg()[0]:.1f} at the end)")


if __name__ == "__main__":
    main()
