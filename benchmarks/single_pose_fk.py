"""Forward kinematics of one pose: the numpy solver, the compiled solver, and a batch, same run.

    python benchmarks/single_pose_fk.py [--poses 200] [--repeats 7]

Times, on the same random workspace poses (Newton from the home pose, the project's
tolerance and singularity rule):

* ``numpy, one pose``: :func:`stewart_dyn.model.kinematics.forward_kinematics` called with one
  pose (what ``Platform.forward_kinematics`` ran before :mod:`stewart_dyn.model.fk_native`);
* ``compiled, one pose``: ``Platform.forward_kinematics`` with one pose (the C solver of
  :mod:`stewart_dyn.model.fk_native` through ctypes, Python argument handling included);
* ``C call alone``: the ctypes call of ``stewart_fk_solve`` on prepared buffers (the
  floor of any Python wrapper);
* ``numpy, batch``: the batched solver on all the poses at once, per pose.

Prints microseconds per call (min and median over interleaved repeats), the ratios to
the compiled path, the largest disagreement between the paths (m, rad), the compile or
cache-load time of the library, and the machine load (``uptime``) before and after.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import random_poses  # noqa: E402

from stewart_dyn import Platform  # noqa: E402
from stewart_dyn.core.compile_cache import cpu_model  # noqa: E402
from stewart_dyn.model import fk_native  # noqa: E402
from stewart_dyn.model import kinematics as kin  # noqa: E402


def uptime() -> str:
    """The ``uptime`` line (load averages over 1, 5 and 15 min)."""
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def per_call(fn, calls: int) -> float:
    """Mean wall time (us) of ``fn()`` over ``calls`` calls."""
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e6


def one_by_one(fk, l: np.ndarray):
    """A function running ``fk`` on each row of ``l`` in turn."""
    def run() -> None:
        for row in l:
            fk(row)
    return run


def raw_calls(plat: Platform, l: np.ndarray):
    """The bare ctypes calls of ``stewart_fk_solve`` on each row (buffers prepared)."""
    solver = fk_native.solver()
    assert solver is not None, "no C compiler"
    geometry, buf = solver.geometry(plat)[1], solver.buffers
    buf.q0[:] = plat.home_pose
    buf.options[:] = (kin.FK_TOLERANCE, kin.FK_MAX_ITERATIONS, kin.SINGULAR_CONDITION)
    rows = [np.ascontiguousarray(r) for r in l]

    def run() -> None:
        for row in rows:
            buf.l[:] = row
            solver.solve(geometry, *buf.addresses)
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--poses", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; numpy {np.__version__}")
    print(f"load before: {uptime()}")
    plat = Platform.from_urdf()
    q = random_poses(plat, args.poses, seed=1)
    l = plat.inverse_kinematics(q)
    t0 = time.perf_counter()
    fk_native.solver()
    print(f"compiled library ready in {time.perf_counter() - t0:.3f} s (compile on a cache miss, "
          f"else a sha256-checked load): {fk_native.solver().path}")
    n = len(l)
    paths = {"numpy, one pose": (one_by_one(lambda x: kin.forward_kinematics(plat, x), l), n),
             "compiled, one pose": (one_by_one(plat.forward_kinematics, l), n),
             "C call alone": (raw_calls(plat, l), n),
             "numpy, batch": (lambda: kin.forward_kinematics(plat, l), n)}
    times: dict[str, list[float]] = {name: [] for name in paths}
    for fn, _ in paths.values():
        fn()                                                  # warm up
    for _ in range(args.repeats):
        for name, (fn, poses) in paths.items():
            times[name].append(per_call(fn, 1) / poses)
    compiled = np.array([plat.forward_kinematics(x) for x in l])
    numpy_one = np.array([kin.forward_kinematics(plat, x) for x in l])
    print(f"{n} poses, {args.repeats} interleaved repeats; us per pose (min / median), "
          "ratio of the medians to the compiled path:")
    ref = float(np.median(times["compiled, one pose"]))
    for name, t in times.items():
        med = float(np.median(t))
        print(f"  {name:<20} {min(t):8.2f} / {med:8.2f} us   x{med / ref:7.2f}")
    print(f"max |compiled - numpy one pose| = {np.abs(compiled - numpy_one).max():.2e}; "
          f"max |compiled - drawn pose| = {np.abs(compiled - q).max():.2e} (m, rad)")
    print(f"load after: {uptime()}")


if __name__ == "__main__":
    main()
