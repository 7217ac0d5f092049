"""Checked array arguments and results, shared by :mod:`stewart_dyn.model.kinematics` and
:mod:`stewart_dyn.model.dynamics` (re-exported by :mod:`stewart_dyn.model.kinematics`).

Every error names the argument and, for a shape, the allowed shapes.
"""

from __future__ import annotations

import numpy as np

from .exceptions import InputError, SingularityError


def as_array(x, name: str, *, last: int = 6) -> np.ndarray:
    """``x`` as a finite float array of shape ``(last,)`` or ``(N, last)``, else InputError."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != last:
        raise InputError(f"{name} must have shape ({last},) or (N, {last}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InputError(f"{name} has a non-finite entry at index {bad}: {arr[tuple(bad)]}")
    return arr


def matching_batches(name_a: str, a: np.ndarray, name_b: str, b: np.ndarray) -> None:
    """InputError unless ``a`` and ``b`` are one state each, or batches of one length
    (or one of them is a single state, broadcast over the other's batch)."""
    if a.ndim == 2 and b.ndim == 2 and len(a) != len(b) and 1 not in (len(a), len(b)):
        raise InputError(f"{name_b} has shape {b.shape}, {name_a} has shape {a.shape}: a batch "
                         f"of {name_b} must have the batch length of {name_a} ({len(a)}, 6), or be "
                         "one state (6,)")


def finite_result(arr, what: str, q: np.ndarray):
    """``arr`` if every entry is finite, else InputError naming the (first) bad pose."""
    for a in (arr if isinstance(arr, tuple) else (arr,)):
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            pose = q if q.ndim == 1 else q[bad[0]] if len(q) > 1 else q[0]
            raise InputError(f"{what} is not finite at pose q = {np.asarray(pose).tolist()}: the pose "
                             "is degenerate (a leg of zero length, a leg along its U joint's axis, "
                             "or numbers too large for float)")
    return arr


def solve(A, b, what: str, q) -> np.ndarray:
    """:func:`numpy.linalg.solve`, raising SingularityError for a singular ``A``."""
    try:
        with np.errstate(all="ignore"):
            return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        raise SingularityError(f"{what} is singular at pose q = {np.asarray(q).tolist()}") from None
