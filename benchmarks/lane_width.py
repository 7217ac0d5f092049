"""SIMD width against batch size: 4 float64 lanes, the widest, and the default plan of both.

    python benchmarks/lane_width.py [--plant experiment] [--seconds 3] [--sizes 1 2 3 4 6 8 12 16 24 40]
                                    [--repeats 5] [--threads 2]

The closed-loop PD rows of ``benchmarks/plant_speed.py`` (same controller and references) at
each batch size, float64 lanes 4 (the default) and the CPU's widest
(:func:`stewart_dyn.sim.simd.native_lanes`: 8 with AVX-512), both with
:func:`stewart_dyn.sim.batch.lane_groups`' rule (full groups, a remainder of more than half a
group padded, a smaller one scalar), and ``ClosedLoop``'s default (4 lanes, and groups of the
widest in front where :func:`stewart_dyn.sim.batch.lane_plan` expects them to end the batch
sooner), timed interleaved, ``--repeats`` rounds: wall milliseconds per batch (min) and the
ratios of 4 lanes to the others (> 1: faster than 4 lanes). A lane reproduces the scalar
library to the bit at any width (``tests/test_simd.py``), so the choice is speed only. The
GA's batches run from its population (40 for the paper's GA) down to the 1-3 new designs of
late generations on the design grid (``README``, paper-scale GA).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from plant_speed import check_closed_loop, closed_loop, closed_loop_reference

from stewart_dyn import Platform
from stewart_dyn.sim.batch import lane_plan
from stewart_dyn.sim.compiled import cpu_model
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simd import native_lanes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", choices=("simulation", "experiment"), default="experiment")
    ap.add_argument("--seconds", type=float, default=3.0, help="closed-loop trajectory length (s)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 3, 4, 6, 8, 12, 16, 24, 40])
    ap.add_argument("--repeats", type=int, default=5, help="interleaved rounds")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    widest = native_lanes("float64")
    if widest <= 4:
        raise SystemExit(f"this CPU's widest float64 lanes are {widest}: nothing wider than the default 4 to compare")
    plat = Platform.from_urdf()
    config = PlantConfig.simulation() if args.plant == "simulation" else PlantConfig.experiment()
    loops = {lanes: closed_loop(plat, config, args.threads, lanes) for lanes in (4, widest, None)}
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start; "
          f"{args.plant} plant, {args.threads} threads, trajectories of {args.seconds:g} s, "
          f"{args.repeats} interleaved rounds")
    print(f"{'batch':>5s} {'x4 ms':>9s} {f'x{widest} ms':>9s} {'default ms':>10s} {f'x4 / x{widest}':>9s} "
          f"{'x4 / default':>12s}  default plan")
    for n in args.sizes:
        ref = closed_loop_reference(plat, n, args.seconds)
        best: dict[int | None, float] = {lanes: np.inf for lanes in loops}
        for _ in range(args.repeats):
            for lanes, loop in loops.items():
                t0 = time.perf_counter()
                check_closed_loop(loop.run(ref, seed=0))
                best[lanes] = min(best[lanes], time.perf_counter() - t0)
        groups, singles = lane_plan(n, 4, args.threads, widest)
        plan = " + ".join([str(len(g)) for g in groups] + ["1"] * len(singles))
        print(f"{n:5d} {best[4] * 1e3:9.1f} {best[widest] * 1e3:9.1f} {best[None] * 1e3:10.1f} "
              f"{best[4] / best[widest]:9.2f} {best[4] / best[None]:12.2f}  {plan}", flush=True)
    print(f"(load average {os.getloadavg()[0]:.1f} at the end)")


if __name__ == "__main__":
    main()
