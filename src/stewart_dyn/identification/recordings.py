r"""Recordings of one position-controlled axis: reading (CSV, MATLAB ``.mat``) and checks.

A recording holds, sampled uniformly at :math:`T_s`:

- ``time`` (s);
- ``position`` :math:`x` (m; ``position_unit="mm"`` scales a record in mm);
- ``input`` :math:`u` (optional): what drives the axis (valve command in V, drive current
  in A, force demand in N, ...), in the unit that the input gain :math:`k` (N per unit)
  refers to;
- ``reference`` :math:`r` (optional, m): the position set-point of a closed loop.

At least one of ``input`` and ``reference`` is needed (a reference alone identifies the
axis through a stated controller, :mod:`.axis_sim`).

Formats
-------
CSV
    The format of :mod:`.recorded` (``# key = value`` metadata lines, one header line,
    one sample per row), any column names; default names ``time_s``, ``position_m``,
    ``command`` (reference) and ``input``/``valve_v``.
MATLAB ``.mat`` (v4 to v7, :func:`scipy.io.loadmat`)
    One variable per signal (vectors of equal length), or fields of a struct named
    ``STRUCT.FIELD``. A v7.3 file (HDF5) is read with h5py when it is installed, else it
    is an error saying how to save it as v7 (``save(FILE, ..., '-v7')``).

Checks (:func:`check_recording`): non-finite samples, non-uniform or non-increasing time,
too few samples, a position that looks like millimetres (peak-to-peak above
:data:`MAX_STROKE_M`) or that does not move are errors; a clipped position and a saturated
input (the extreme value held for at least :data:`MIN_RUN` samples) are flags, and those
samples are left out of the fits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.io import loadmat

from ..core.exceptions import ConfigurationError, IdentificationError
from .recorded import _parse_rows, numeric_table

__all__ = ["AxisRecording", "DEFAULT_COLUMNS", "MAX_STROKE_M", "MIN_RUN", "check_recording",
           "parse_columns", "read_recording", "recording_from_arrays"]

#: Signal roles and the names looked for when ``--columns`` does not name them.
DEFAULT_COLUMNS: dict[str, tuple[str, ...]] = {
    "time": ("time_s", "time", "t"), "position": ("position_m", "position", "x", "y"),
    "input": ("input", "valve_v", "u"), "reference": ("command", "reference", "r")}
#: A position whose peak-to-peak exceeds this (m) is taken for a wrong unit (mm).
MAX_STROKE_M = 2.0
#: Samples an extreme value must be held to count as clipping / saturation.
MIN_RUN = 10
_SCALE = {"m": 1.0, "mm": 1e-3}


@dataclass(frozen=True)
class AxisRecording:
    """One recorded run of an axis (SI units; see the module docstring).

    Attributes
    ----------
    source : str
        File (or description) it came from.
    time, position : ndarray, shape (n,)
        s, m.
    input, reference : ndarray or None
        Input (its own unit) and position reference (m).
    flags : tuple of str
        ``position_clipped``, ``input_saturated``.
    valid : ndarray of bool
        Samples the fits may use (False on clipped / saturated runs).
    """

    source: str
    time: np.ndarray
    position: np.ndarray
    input: np.ndarray | None = None
    reference: np.ndarray | None = None
    flags: tuple[str, ...] = ()
    valid: np.ndarray = field(default_factory=lambda: np.ones(0, bool))

    @property
    def dt(self) -> float:
        """Sample period :math:`T_s` (s)."""
        return float((self.time[-1] - self.time[0]) / (self.time.size - 1))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.size)


def parse_columns(text: str | None) -> dict[str, str]:
    """``"time=t,input=u,position=x[,reference=r]"`` -> ``{role: name}``."""
    if not text:
        return {}
    out: dict[str, str] = {}
    for item in text.split(","):
        role, sep, name = item.partition("=")
        role, name = role.strip(), name.strip()
        if not sep or role not in DEFAULT_COLUMNS or not name:
            raise ConfigurationError(f"--columns item {item!r}: expected ROLE=NAME with ROLE one of "
                                     f"{', '.join(DEFAULT_COLUMNS)}")
        out[role] = name
    return out


def _pick(source: str, available: dict[str, np.ndarray], columns: dict[str, str]
          ) -> dict[str, np.ndarray | None]:
    chosen: dict[str, np.ndarray | None] = {}
    for role, defaults in DEFAULT_COLUMNS.items():
        if role in columns:
            if columns[role] not in available:
                raise ConfigurationError(f"{source}: no column/variable {columns[role]!r} for {role} "
                                         f"(the file has: {', '.join(sorted(available))})")
            chosen[role] = available[columns[role]]
        else:
            chosen[role] = next((available[d] for d in defaults if d in available), None)
    for role in ("time", "position"):
        if chosen[role] is None:
            raise ConfigurationError(f"{source}: no {role} signal: name it with --columns "
                                     f"{role}=NAME (the file has: {', '.join(sorted(available))})")
    if chosen["input"] is None and chosen["reference"] is None:
        raise ConfigurationError(f"{source}: neither an input nor a reference signal: name one with "
                                 f"--columns input=NAME or reference=NAME (the file has: "
                                 f"{', '.join(sorted(available))})")
    return chosen


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    _, header, rows = _parse_rows(path)
    data = numeric_table(path, header, rows)
    return {name: data[:, j] for j, name in enumerate(header)}


def _flatten_mat(prefix: str, value: object, out: dict[str, np.ndarray]) -> None:
    if hasattr(value, "_fieldnames"):                 # scipy.io.matlab.mat_struct
        for name in value._fieldnames:
            _flatten_mat(f"{prefix}.{name}", getattr(value, name), out)
        return
    arr = np.asarray(value)
    if arr.dtype.kind in "fiub" and arr.size > 1 and arr.squeeze().ndim == 1:
        out[prefix] = arr.astype(float).ravel()


def _read_hdf5(path: Path) -> dict[str, np.ndarray]:
    try:
        import h5py  # optional: MATLAB v7.3 files
    except ImportError:
        raise ConfigurationError(
            f"{path}: a MATLAB v7.3 (HDF5) file, which scipy cannot read: install h5py "
            f"(pip install h5py) or save it from MATLAB as v7: save('{path.name}', ..., '-v7')") from None
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as fh:
        def visit(name: str, obj: object) -> None:
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu" and obj.size > 1:
                arr = np.asarray(obj, dtype=float)
                if arr.squeeze().ndim == 1:
                    out[name.replace("/", ".")] = arr.ravel()
        fh.visititems(visit)
    return out


def _read_mat(path: Path) -> dict[str, np.ndarray]:
    with path.open("rb") as fh:
        head = fh.read(128)
    if len(head) == 128 and head[124:126] in (b"\x00\x02", b"\x02\x00") and b"7.3" in head[:116]:
        return _read_hdf5(path)
    try:
        raw = loadmat(path, squeeze_me=True, struct_as_record=False)
    except (ValueError, TypeError, OSError) as exc:
        raise ConfigurationError(f"{path}: not a readable MATLAB file ({exc})") from None
    out: dict[str, np.ndarray] = {}
    for name, value in raw.items():
        if not name.startswith("__"):
            _flatten_mat(name, value, out)
    return out


def read_recording(path: str | Path, columns: dict[str, str] | None = None, *,
                   position_unit: Literal["m", "mm"] = "m") -> AxisRecording:
    """Read a CSV or ``.mat`` recording and check it (:func:`check_recording`).

    Parameters
    ----------
    path : path
        ``*.csv`` / ``*.txt`` or ``*.mat``.
    columns : dict, optional
        ``{role: name}`` (:func:`parse_columns`); roles not given take the default names.
    position_unit : {"m", "mm"}
        Unit of the position and reference signals in the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"recording {path} does not exist")
    available = _read_mat(path) if path.suffix.lower() == ".mat" else _read_csv(path)
    sig = _pick(str(path), available, columns or {})
    return recording_from_arrays(sig["time"], sig["position"], input=sig["input"],
                                 reference=sig["reference"], source=str(path),
                                 position_unit=position_unit)


def recording_from_arrays(time, position, *, input=None, reference=None, source: str = "arrays",
                          position_unit: Literal["m", "mm"] = "m") -> AxisRecording:
    """An :class:`AxisRecording` from arrays, checked (:func:`check_recording`)."""
    if position_unit not in _SCALE:
        raise ConfigurationError(f"position unit must be 'm' or 'mm', got {position_unit!r}")
    scale = _SCALE[position_unit]

    def arr(v, s=1.0):
        return None if v is None else s * np.asarray(v, dtype=float).ravel()

    rec = AxisRecording(source, arr(time), arr(position, scale), arr(input), arr(reference, scale))
    return check_recording(rec)


def _held_extremes(x: np.ndarray) -> np.ndarray:
    """Mask of samples inside runs of >= MIN_RUN equal samples at the max or min of ``x``."""
    mask = np.zeros(x.size, bool)
    for level in (x.max(), x.min()):
        at = np.concatenate([[False], x == level, [False]])
        edges = np.flatnonzero(np.diff(at.astype(int)))
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start >= MIN_RUN:
                mask[start:stop] = True
    return mask


def check_recording(rec: AxisRecording) -> AxisRecording:
    """Validate ``rec`` (errors and flags in the module docstring); returns it with
    ``flags`` and ``valid`` set.

    Raises
    ------
    IdentificationError
        Naming the signal, the sample and the value.
    """
    signals = {"time": rec.time, "position": rec.position, "input": rec.input,
               "reference": rec.reference}
    n = rec.time.size
    for name, x in signals.items():
        if x is None:
            continue
        if x.size != n:
            raise IdentificationError(f"{rec.source}: {name} has {x.size} samples, time has {n}")
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise IdentificationError(f"{rec.source}: {name} sample {bad[0]} is {float(x[bad[0]])} "
                                      f"({bad.size} non-finite samples): cut the record or repair them")
    if n < 100:
        raise IdentificationError(f"{rec.source}: {n} samples; at least 100 are needed")
    dt = np.diff(rec.time)
    step = float(np.median(dt))
    k = int(np.argmax(np.abs(dt - step)))
    if not step > 0.0 or abs(dt[k] - step) > 0.01 * step:
        raise IdentificationError(f"{rec.source}: time is not uniformly increasing: step {k} is "
                                  f"{dt[k]:.6g} s, the median step {step:.6g} s (allowed: within 1 %); "
                                  "resample the record onto a uniform time base")
    span = float(np.ptp(rec.position))
    if span > MAX_STROKE_M:
        raise IdentificationError(f"{rec.source}: position spans {span:.4g} (peak to peak); an axis "
                                  f"stroke in metres is below {MAX_STROKE_M:g}: is the position in mm? "
                                  "(give --position-unit mm)")
    if not span > 1e-9:
        raise IdentificationError(f"{rec.source}: the position does not move (peak to peak "
                                  f"{span:.3g} m): nothing to identify")
    flags, valid = [], np.ones(n, bool)
    clipped = _held_extremes(rec.position)
    if clipped.any():
        flags.append("position_clipped")
        valid &= ~clipped
    if rec.input is not None:
        saturated = _held_extremes(rec.input)
        if saturated.any():
            flags.append("input_saturated")
            valid &= ~saturated
    if valid.mean() < 0.5:
        raise IdentificationError(f"{rec.source}: {100 * (1 - valid.mean()):.0f} % of the samples are "
                                  f"clipped or saturated ({', '.join(flags)}): record within the "
                                  "sensor's range and below the input's limit")
    return AxisRecording(rec.source, rec.time, rec.position, rec.input, rec.reference,
                         tuple(flags), valid)
