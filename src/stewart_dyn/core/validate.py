r"""Checked arguments at the boundary of the public API and of the command line.

One set of checks for every public function and constructor: a scalar is a finite real
number inside its interval (:func:`number`, :func:`positive`, :func:`nonnegative`), a
count an integer inside its range (:func:`integer`), an array of the expected shape with
finite entries (:func:`array`), a job no larger than the memory there is (:func:`memory`).
Each failure is a project exception (:class:`~stewart_dyn.core.exceptions.InputError` for a
function argument, :class:`~stewart_dyn.core.exceptions.ConfigurationError` for a
configuration field) whose message names the argument, its value, its unit and the allowed
range, e.g. ``PlantConfig.plant_dt = 0.0 s lies outside the allowed range (0, 1] s``.

The command line parses every numeric option through the same ranges: :func:`float_option`
(and its short forms :func:`positive_float`, :func:`nonnegative_float`,
:func:`finite_float`) and :func:`int_range` build argparse ``type=`` functions, so that
``--timestep -1`` is ``argument --timestep: --timestep = -1.0 s lies outside the allowed
range (0, inf) s`` and exit status 2 before anything runs.

>>> positive(0.01, "plant_dt", "s")
0.01
>>> number(-1.0, "timestep", unit="s", low=0.0, closed_low=False)
Traceback (most recent call last):
...
stewart_dyn.core.exceptions.InputError: timestep = -1.0 s lies outside the allowed range (0, inf) s
"""

from __future__ import annotations

import argparse
import math
import os
import resource
from pathlib import Path
from typing import Callable

import numpy as np

from .exceptions import InputError, StewartDynError

#: The exception type a check raises (InputError or ConfigurationError).
ErrorType = type[StewartDynError]


def interval_text(low: float, high: float, *, closed_low: bool = True, closed_high: bool = True,
                  unit: str = "") -> str:
    """``[low, high] unit`` with round or square brackets for open or closed ends (an
    infinite end is always open)."""
    left = "[" if closed_low and math.isfinite(low) else "("
    right = "]" if closed_high and math.isfinite(high) else ")"
    return f"{left}{low:g}, {high:g}{right} {unit}".strip()


def _with_unit(value, unit: str) -> str:
    return f"{value!r} {unit}".strip()


def number(value, name: str, *, unit: str = "", low: float = -math.inf, high: float = math.inf,
           closed_low: bool = True, closed_high: bool = True, error: ErrorType = InputError) -> float:
    r"""``value`` as a float if it is a finite real number in the interval
    :math:`[low, high]` (ends open where ``closed_low``/``closed_high`` are false), else
    ``error`` naming ``name``, the value, ``unit`` and the interval."""
    allowed = interval_text(low, high, closed_low=closed_low, closed_high=closed_high, unit=unit)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{name} = {value!r} must be a real number in {allowed}")
    x = float(value)
    above = x >= low if closed_low else x > low
    below = x <= high if closed_high else x < high
    if not (math.isfinite(x) and above and below):
        raise error(f"{name} = {_with_unit(x, unit)} lies outside the allowed range {allowed}")
    return x


def positive(value, name: str, unit: str = "", *, high: float = math.inf,
             error: ErrorType = InputError) -> float:
    """``value`` as a float in :math:`(0, high]`, else ``error`` (:func:`number`)."""
    return number(value, name, unit=unit, low=0.0, high=high, closed_low=False, error=error)


def nonnegative(value, name: str, unit: str = "", *, high: float = math.inf,
                error: ErrorType = InputError) -> float:
    """``value`` as a float in :math:`[0, high]`, else ``error`` (:func:`number`)."""
    return number(value, name, unit=unit, low=0.0, high=high, error=error)


def integer(value, name: str, *, low: int | None = None, high: int | None = None, unit: str = "",
            error: ErrorType = InputError) -> int:
    """``value`` as an int (a Python or numpy integer, not a bool or a float) in
    ``[low, high]`` (an end ``None`` is unbounded), else ``error`` naming the range."""
    lo, hi = -math.inf if low is None else low, math.inf if high is None else high
    allowed = f"an integer in {interval_text(lo, hi, unit=unit)}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise error(f"{name} = {value!r} must be {allowed}")
    if not lo <= value <= hi:
        raise error(f"{name} = {_with_unit(int(value), unit)} lies outside the allowed range: {allowed}")
    return int(value)


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def array(value, name: str, shapes: tuple[tuple[int | None, ...], ...], *, unit: str = "",
          error: ErrorType = InputError) -> np.ndarray:
    """``value`` as a float array of one of ``shapes`` (``None``: any length >= 1) with
    finite entries, else ``error`` naming the shape or the first non-finite index."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} = {value!r} must be an array of numbers ({unit or '-'})") from None
    ok = any(arr.ndim == len(s) and all(n == k if k is not None else n >= 1 for n, k in zip(arr.shape, s))
             for s in shapes)
    if not ok:
        allowed = " or ".join(_shape_text(s) for s in shapes)
        raise error(f"{name} must have shape {allowed}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise error(f"{name} has a non-finite entry at index {bad}: {arr[tuple(bad)]} {unit}".rstrip())
    return arr


def _cgroup_free() -> int | None:
    """Bytes the process's cgroup (v2) may still allocate, ``None`` if unlimited/unknown."""
    try:
        rel = Path("/proc/self/cgroup").read_text().strip().split("::")[-1]
        folder = Path("/sys/fs/cgroup") / rel.lstrip("/")
        limit = (folder / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return int(limit) - int((folder / "memory.current").read_text())
    except (OSError, ValueError, IndexError):
        return None


def available_memory() -> int | None:
    """Memory this process can allocate now (bytes): the least of the free physical memory,
    what its cgroup allows and its address-space limit (``RLIMIT_AS``, less what it maps);
    ``None`` where the system says none of these."""
    bounds: list[int] = []
    try:
        bounds.append(int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE")))
    except (ValueError, OSError, AttributeError):
        pass
    cgroup = _cgroup_free()
    if cgroup is not None:
        bounds.append(cgroup)
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft != resource.RLIM_INFINITY:
        try:
            mapped = int(Path("/proc/self/statm").read_text().split()[0]) * int(os.sysconf("SC_PAGE_SIZE"))
        except (OSError, ValueError, IndexError):
            mapped = 0
        bounds.append(soft - mapped)
    return max(0, min(bounds)) if bounds else None


_ASK = -1


def memory(needed: int, what: str, hint: str = "run fewer trajectories or shorter references per call",
           *, available: int | None = _ASK) -> None:
    """InputError, with both numbers, when ``what`` needs more than ``available`` bytes
    (default :func:`available_memory`; ``None``: unknown, no check)."""
    free = available_memory() if available == _ASK else available
    if free is not None and needed > free:
        raise InputError(f"{what} needs {needed / 2**30:.3g} GiB of memory, {free / 2**30:.3g} GiB are "
                         f"available: {hint}")


# -- the command line's typed options --------------------------------------------------------
def float_option(option: str, *, unit: str = "", low: float = -math.inf, high: float = math.inf,
                 closed_low: bool = True, closed_high: bool = True) -> Callable[[str], float]:
    """An argparse ``type=`` parsing ``option``'s text as a finite float in the interval
    (:func:`number`); anything else is the ArgumentTypeError argparse reports, exit 2."""
    allowed = interval_text(low, high, closed_low=closed_low, closed_high=closed_high, unit=unit)

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} = {text!r} is not a number; allowed: "
                                             f"{allowed}") from None
        try:
            return number(value, option, unit=unit, low=low, high=high, closed_low=closed_low,
                          closed_high=closed_high)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = f"{option} ({allowed})"
    return parse


def positive_float(option: str, unit: str = "", high: float = math.inf) -> Callable[[str], float]:
    """:func:`float_option` in :math:`(0, high]`."""
    return float_option(option, unit=unit, low=0.0, high=high, closed_low=False)


def nonnegative_float(option: str, unit: str = "", high: float = math.inf) -> Callable[[str], float]:
    """:func:`float_option` in :math:`[0, high]`."""
    return float_option(option, unit=unit, low=0.0, high=high)


def finite_float(option: str, unit: str = "") -> Callable[[str], float]:
    """:func:`float_option` on the whole real line (finite only)."""
    return float_option(option, unit=unit)


def int_range(option: str, low: int | None = None, high: int | None = None,
              unit: str = "") -> Callable[[str], int]:
    """An argparse ``type=`` parsing ``option``'s text as an integer in ``[low, high]``
    (:func:`integer`)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            lo = "-inf" if low is None else low
            hi = "inf" if high is None else high
            raise argparse.ArgumentTypeError(f"{option} = {text!r} is not an integer; allowed: an "
                                             f"integer in [{lo}, {hi}] {unit}".rstrip()) from None
        try:
            return integer(value, option, low=low, high=high, unit=unit)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.__name__ = f"{option} (integer)"
    return parse
