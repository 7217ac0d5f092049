"""Batched forward kinematics: the current solver against the previous one, same run.

    python benchmarks/kinematics_speed.py [--poses 1000] [--repeats 7]

The previous solver (kept below as :func:`fk_svd_every_iterate`) ran an SVD
(``np.linalg.cond``) and a batched Jacobian at every Newton iterate. The current one
(:func:`stewart_dyn.model.kinematics.forward_kinematics`) applies the same cond > 1e6 rule
through Weyl bounds (SVD only where they do not certify), builds the leg geometry with
one BLAS product and takes the first step from the common start with one Jacobian.
Prints microseconds per pose for both (min and median of interleaved repeats), their
ratio, and the round-trip error of both on the same random workspace poses.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import random_poses  # noqa: E402

from stewart_dyn import Platform  # noqa: E402
from stewart_dyn.model import kinematics as kin  # noqa: E402
from stewart_dyn.sim.compiled import cpu_model  # noqa: E402
from stewart_dyn.core.exceptions import SingularityError  # noqa: E402


def fk_svd_every_iterate(plat, l: np.ndarray) -> np.ndarray:
    """The previous batched Newton solver (from home), verbatim apart from error messages."""
    L = np.atleast_2d(l)
    q = np.broadcast_to(plat.home_pose, L.shape).copy()
    active = np.ones(len(L), dtype=bool)
    for it in range(kin.FK_MAX_ITERATIONS + 1):
        res = kin.inverse_kinematics(plat, q[active]) - L[active]
        done = np.max(np.abs(res), axis=-1) < kin.FK_TOLERANCE
        active[np.flatnonzero(active)[done]] = False
        if not active.any():
            break
        if it == kin.FK_MAX_ITERATIONS:
            raise RuntimeError("no convergence")
        J = kin.jacobian(plat, q[active])
        if np.any(np.linalg.cond(J) > kin.SINGULAR_CONDITION):
            raise SingularityError("singular")
        q[active] -= np.linalg.solve(J, res[~done][..., None])[..., 0]
    return q[0] if np.ndim(l) == 1 else q


def seconds(fn, calls: int) -> float:
    """Mean wall time (s) of ``fn()`` over ``calls`` calls."""
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def interleaved(fns: dict, calls: int, repeats: int) -> dict:
    """``{name: [s per call, ...]}``, the functions timed in turn ``repeats`` times."""
    for fn in fns.values():
        fn()
    out = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            out[name].append(seconds(fn, calls))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    plat = Platform.from_urdf()
    q = random_poses(plat, args.poses, seed=1)
    l = plat.inverse_kinematics(q)
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; numpy {np.__version__}; "
          f"{args.poses} random workspace poses, "
          f"Newton from the home pose, tolerance {kin.FK_TOLERANCE:g} m")
    its = kin.forward_kinematics_report(plat, l).iterations
    print(f"Newton iterations per pose (both solvers: the same Newton iterates, up to rounding): "
          f"{dict(enumerate(np.bincount(its).tolist()))}")
    for name, fk in (("previous (SVD every iterate)", fk_svd_every_iterate),
                     ("current (Weyl-certified)", lambda p, x: kin.forward_kinematics(p, x))):
        err = np.abs(fk(plat, l) - q).max()
        print(f"round trip |q_fk - q|max, {name:28s}: {err:.2e} (m or rad)")
    rows = [("batch", l, 10, args.poses), ("single pose", l[0], 200, 1)]
    print(f"{'case':12s} {'solver':30s} {'min us/pose':>12s} {'median':>10s}")
    for case, x, calls, n in rows:
        t = interleaved({"previous (SVD every iterate)": lambda x=x: fk_svd_every_iterate(plat, x),
                         "current (Weyl-certified)": lambda x=x: kin.forward_kinematics(plat, x)},
                        calls, args.repeats)
        stats = {k: (min(v) / n * 1e6, float(np.median(v)) / n * 1e6) for k, v in t.items()}
        for name, (lo, med) in stats.items():
            print(f"{case:12s} {name:30s} {lo:12.2f} {med:10.2f}")
        (p_lo, p_med), (c_lo, c_med) = stats.values()
        print(f"{case:12s} {'ratio previous/current':30s} {p_lo / c_lo:12.2f} {p_med / c_med:10.2f}")


if __name__ == "__main__":
    main()
