r"""Running a compiled rollout chunk function over a batch: lanes, threads, chunks.

:meth:`stewart_dyn.sim.simulate.ClosedLoop.run` prepares, per trajectory ``k``, the rollout
state ``s[k]`` and the per-sample inputs ``rw[k]`` (reference and noise), and
:func:`run_batch` fills ``records[k]``. The compiled function advances one trajectory
(scalar library) or ``lanes`` trajectories at once (SIMD library, :mod:`stewart_dyn.sim.simd`)
by ``chunk`` controller samples per call; the calls take numpy buffers without conversion
and release the GIL (:class:`~stewart_dyn.sim.compiled.NativeFunction`), so a pool of
``threads`` threads runs the tasks (lane groups first, the widest in front
(:func:`lane_plan`), then single trajectories), each thread taking the next task when it
finishes one. Trajectories never interact: a
trajectory's records do not depend on the task, lane or thread that ran it (up to the
last bits of fused multiply-adds between the scalar and the SIMD library).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any, Protocol

import numpy as np

from .compiled import NativeFunction


class LaneFunction(Protocol):
    """What a lanes-wide chunk function offers (:class:`NativeFunction` or a scalar stand-in)."""

    def workspace(self) -> Any: ...

    def __call__(self, arrays: list[np.ndarray], workspace: Any) -> None: ...


def lane_groups(n: int, lanes: int, pad_all: bool = False) -> tuple[list[np.ndarray], list[int]]:
    """Trajectory indices of the SIMD groups and of the single (scalar) runs.

    Full groups of ``lanes``; a remainder of more than half a group (any remainder with
    ``pad_all``: float32 or mixed lanes, so that no trajectory runs in the float64 scalar library
    instead) is padded (its trajectories' indices repeated, the padded lanes discarded):
    one SIMD call costs about what ``lanes / 2`` scalar ones do. A smaller remainder runs scalar.
    """
    if lanes <= 1:
        return [], list(range(n))
    full = n - n % lanes
    groups = [np.arange(k, k + lanes) for k in range(0, full, lanes)]
    rest = list(range(full, n))
    if rest and (pad_all or 2 * len(rest) > lanes):
        groups.append(np.array(rest + [rest[-1]] * (lanes - len(rest))))
        rest = []
    return groups, rest


#: Trajectories per second of one call of the widest float64 lanes (8 with AVX-512) against
#: calls of 4, the cost model of :func:`lane_plan` (``benchmarks/lane_precision.py``: 1.12-1.41x
#: on the plants' closed loops).
WIDE_SPEEDUP = 1.25


def lane_plan(n: int, lanes: int, threads: int, wide: int | None = None,
              pad_all: bool = False) -> tuple[list[np.ndarray], list[int]]:
    r""":func:`lane_groups` of ``n`` trajectories, with groups of ``wide`` lanes in front where
    they finish the batch sooner on ``threads`` threads.

    A call of ``wide`` lanes costs :math:`(w/\ell)/s` calls of ``lanes`` (:math:`\ell`;
    :math:`s` = :data:`WIDE_SPEEDUP`), a scalar one :math:`2/\ell` (:func:`lane_groups`' rule);
    of the plans "k groups of ``wide``, :func:`lane_groups` of the rest" the one whose tasks,
    taken in order by the first free thread, end first (the fewest wide groups on a tie). Two
    threads: 8 trajectories as 4 + 4, 12 as 8 + 4, 16 as 8 + 8 (``benchmarks/lane_width.py``).
    A wide group costs less per trajectory, so only the last groups (the tail the threads share)
    can favour fewer: k is sought among the ``2 threads + 1`` largest (the same plan as all k,
    tested up to 200 trajectories and 8 threads), a cost linear in ``n`` per batch.
    A lane's result does not depend on its group's width (:mod:`stewart_dyn.sim.simd`).
    """
    if wide is None or wide <= lanes:
        return lane_groups(n, lanes, pad_all)
    plans = []
    most = n // wide
    for k in range(max(0, most - 2 * threads), most + 1):
        groups, singles = lane_groups(n - k * wide, lanes, pad_all)
        costs = [wide / lanes / WIDE_SPEEDUP] * k + [1.0] * len(groups) + [2.0 / lanes] * len(singles)
        plans.append((_makespan(costs, threads), k, groups, singles))
    _, k, groups, singles = min(plans, key=lambda plan: (round(plan[0], 9), plan[1]))
    head = [np.arange(j * wide, (j + 1) * wide) for j in range(k)]
    return head + [g + k * wide for g in groups], [j + k * wide for j in singles]


def _makespan(costs: list[float], threads: int) -> float:
    """When the last of tasks of ``costs`` ends, each taken in order by the first free thread."""
    loads = [0.0] * max(threads, 1)
    for cost in costs:
        loads[loads.index(min(loads))] += cost
    return max(loads)


class ScalarAsLanes:
    """The scalar library called lane by lane behind the SIMD interface (the fallback)."""

    def __init__(self, fn: NativeFunction, lanes: int) -> None:
        self.fn, self.lanes = fn, lanes

    def workspace(self) -> tuple:
        return self.fn.workspace()

    def __call__(self, arrays: list[np.ndarray], workspace: tuple | None = None) -> None:
        work = workspace if workspace is not None else self.workspace()
        s, rw, s_next, rec = arrays
        for lane in range(self.lanes):
            out_s, out_r = np.empty(s.shape[0]), np.empty(rec.shape[:2])
            self.fn([np.ascontiguousarray(s[:, lane]), np.ascontiguousarray(rw[..., lane]), out_s, out_r], work)
            s_next[:, lane], rec[..., lane] = out_s, out_r


def run_batch(scalar: Callable[[], NativeFunction], vector: Callable[[], LaneFunction] | None,
              lanes: int, threads: int, s: np.ndarray, rw: np.ndarray, records: np.ndarray,
              chunk: int, progress: bool = False, pad_all: bool = False,
              wide: tuple[int, Callable[[], LaneFunction]] | None = None) -> None:
    """Advance every trajectory over the horizon, writing ``records`` in place.

    Parameters
    ----------
    scalar, vector : callables returning NativeFunction
        The compiled chunk function, one trajectory per call, and its ``lanes``-wide SIMD
        build (``None``: none); called only if needed (compiling on first use).
    s : ndarray (N, size)
        Initial rollout states.
    rw : ndarray (N, T, 24), C-contiguous
        Inputs per sample; ``T`` a multiple of ``chunk``.
    records : ndarray (N, T, n_record), C-contiguous
        Output, the records of every sample.
    pad_all : bool
        Every trajectory in a SIMD group (:func:`lane_groups`); the groups' state, inputs
        and records are passed in the SIMD function's ``dtype`` (float32 lanes: converted
        once per call, the state kept in float32 between calls).
    wide : (int, callable) or None
        A wider SIMD build and its width, for the groups :func:`lane_plan` gives it (with
        ``vector`` only).
    """
    n, T = rw.shape[:2]
    builds = {} if vector is None else {lanes: vector} | dict([wide] if wide is not None else [])
    groups, singles = lane_plan(n, lanes if builds else 1, threads, max(builds, default=None), pad_all)
    fns = {width: builds[width]() for width in {len(g) for g in groups}}
    one_fn = scalar() if singles else None
    done, lock = [0], threading.Lock()

    def one(k: int) -> int:
        fn = one_fn
        assert fn is not None                    # singles exist, so the scalar build was made
        work, state, nxt = fn.workspace(), np.ascontiguousarray(s[k]), np.empty(s.shape[1])
        for c in range(0, T, chunk):
            fn([state, rw[k, c:c + chunk], nxt, records[k, c:c + chunk]], work)
            state, nxt = nxt, state
        return 1

    def group(idx: np.ndarray) -> int:
        fn, w = fns[len(idx)], len(idx)
        work, dtype = fn.workspace(), getattr(fn, "dtype", np.float64)
        state, nxt = np.ascontiguousarray(s[idx].T, dtype), np.empty((s.shape[1], w), dtype)
        rw_lanes = np.ascontiguousarray(rw[idx].transpose(1, 2, 0), dtype)  # (T, 24, lanes)
        out = np.empty((chunk, records.shape[2], w), dtype)
        real = np.unique(idx, return_index=True)[1]                          # drop padding
        for c in range(0, T, chunk):
            fn([state, rw_lanes[c:c + chunk], nxt, out], work)
            records[idx[real], c:c + chunk] = out[..., real].transpose(2, 0, 1)
            state, nxt = nxt, state
        return len(real)

    tasks: list[Callable[[], int]] = [partial(group, g) for g in groups]
    tasks += [partial(one, k) for k in singles]

    def task(run: Callable[[], int]) -> None:
        finished = run()
        with lock:
            done[0] += finished
            if progress:
                print(f"\r  trajectories: {done[0]} of {n} done", end="", flush=True)

    if threads == 1 or len(tasks) == 1:
        for item in tasks:
            task(item)
    else:
        with ThreadPoolExecutor(max_workers=min(threads, len(tasks))) as pool:
            list(pool.map(task, tasks))
    if progress:
        print()
