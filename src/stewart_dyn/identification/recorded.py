r"""Recorded experiments: the CSV format and identification from recorded data.

Format (UTF-8 text, one sample per row, comma separated)::

    # stewart-dyn recorded experiment
    # fs_hz = 100
    # n_period = 256
    # n_settle = 1
    # direction = expansion
    # loop_gain_n_per_m = 23245
    time_s,command,position_m,valve_v
    0.00,0.000000e+00,1.2e-06,0.0
    ...

- Lines starting with ``#`` are comments; ``# key = value`` lines are metadata. Known keys:
  ``fs_hz`` (sample rate, Hz), ``n_period`` (TSP period, samples), ``n_settle`` (leading
  periods to discard), ``direction`` (``expansion`` / ``retraction``), ``loop_gain_n_per_m``
  (:math:`K = K_p K_{SV}`, N/m) or ``kp_v_per_m`` with ``k_sv_n_per_v``. Other keys are
  kept as text. Arguments of :func:`identify_recorded` override the metadata.
- The first other line is the header. Required columns: ``time_s`` (s, uniformly
  sampled), ``command`` (the reference position sent to the P loop, m) and ``position_m``
  (the measured rod position, m, relative to any fixed point). Further columns (valve
  voltage, pressures, ...) are read and kept but not used.
- The command must be periodic with ``n_period`` up to a linear trend (a TSP on a ramp);
  samples after the last complete period are ignored.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import cast

import numpy as np

from ..core.atomic import atomic_write_text
from ..core.exceptions import ConfigurationError
from ..core.options import Direction
from .experiment import IdentificationResult, analyze
from .fit import FitOptions

__all__ = ["REQUIRED_COLUMNS", "RecordedExperiment", "read_recorded_csv", "write_recorded_csv",
           "identify_recorded"]

#: Columns every recorded CSV must have.
REQUIRED_COLUMNS: tuple[str, str, str] = ("time_s", "command", "position_m")


@dataclass(frozen=True)
class RecordedExperiment:
    """One recorded experiment read from CSV.

    Attributes
    ----------
    path : Path
        The file.
    time_s, command, position_m : ndarray, shape (n,)
        Sample instants (s), command (m) and measured position (m).
    fs : float
        Sample rate (Hz): the ``fs_hz`` metadata if present (checked against the time
        column), else the inverse median time step.
    metadata : dict of str
        ``# key = value`` lines.
    extra : dict of ndarray
        Other columns, by header name.
    """

    path: Path
    time_s: np.ndarray
    command: np.ndarray
    position_m: np.ndarray
    fs: float
    metadata: dict[str, str] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def meta_float(self, key: str) -> float | None:
        """Metadata ``key`` as a float (None when absent)."""
        if key not in self.metadata:
            return None
        try:
            return float(self.metadata[key])
        except ValueError:
            raise ConfigurationError(f"{self.path}: metadata '{key}' = "
                                     f"{self.metadata[key]!r} is not a number") from None

    def meta_int(self, key: str) -> int | None:
        """Metadata ``key`` as an integer (None when absent)."""
        value = self.meta_float(key)
        if value is not None and value != int(value):
            raise ConfigurationError(f"{self.path}: metadata '{key}' must be an integer, "
                                     f"got {self.metadata[key]!r}")
        return None if value is None else int(value)


def _parse_rows(path: Path) -> tuple[dict[str, str], list[str], list[tuple[int, list[str]]]]:
    metadata: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    lineno = 0
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            for lineno, row in enumerate(csv.reader(fh), start=1):
                if not row or not "".join(row).strip():
                    continue
                if row[0].lstrip().startswith("#"):
                    text = ",".join(row).lstrip()[1:]
                    if "=" in text:
                        key, value = text.split("=", 1)
                        metadata[key.strip()] = value.strip()
                    continue
                if header is None:
                    header = [c.strip() for c in row]
                else:
                    rows.append((lineno, row))
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"{path}: not a UTF-8 text CSV file (byte {exc.start} is "
                                 f"{exc.object[exc.start:exc.start + 1]!r}): a binary or "
                                 "garbled file?") from None
    except csv.Error as exc:
        raise ConfigurationError(f"{path}:{lineno + 1}: not a readable CSV line ({exc}): a "
                                 "binary or garbled file?") from None
    except OSError as exc:
        raise ConfigurationError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    if header is None:
        raise ConfigurationError(f"{path}: no header line (expected columns "
                                 f"{', '.join(REQUIRED_COLUMNS)})")
    return metadata, header, rows


def numeric_table(path: Path, header: list[str], rows: list[tuple[int, list[str]]]) -> np.ndarray:
    """The rows of :func:`_parse_rows` as a ``(len(rows), len(header))`` float array; a row of
    another length or a field that is not a number is a ConfigurationError naming the file,
    the line and the column."""
    data = np.empty((len(rows), len(header)))
    for i, (lineno, row) in enumerate(rows):
        if len(row) != len(header):
            raise ConfigurationError(f"{path}:{lineno}: {len(row)} fields, header has {len(header)}")
        for j, text in enumerate(row):
            try:
                data[i, j] = float(text)
            except ValueError:
                raise ConfigurationError(f"{path}:{lineno}: column '{header[j]}' value "
                                         f"{text.strip()!r} is not a number") from None
    return data


def read_recorded_csv(path: str | Path) -> RecordedExperiment:
    """Read and validate a recorded experiment (format in the module docstring).

    Raises
    ------
    ConfigurationError
        Missing file or column, a non-numeric or non-finite value (file, line and column
        named), non-uniform or non-increasing time, or ``fs_hz`` metadata that disagrees
        with the time column.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"recorded data file {path} does not exist")
    metadata, header, rows = _parse_rows(path)
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ConfigurationError(f"{path}: missing column(s) {', '.join(missing)} (header: "
                                 f"{', '.join(header)})")
    data = numeric_table(path, header, rows)
    for name in REQUIRED_COLUMNS:
        j = header.index(name)
        bad = np.flatnonzero(~np.isfinite(data[:, j]))
        if bad.size:
            raise ConfigurationError(
                f"{path}:{rows[bad[0]][0]}: column '{name}' is {rows[bad[0]][1][j].strip()!r}; "
                f"{bad.size} non-finite value(s) in the recorded data (NaN/inf cannot be "
                f"identified: cut the record or repair the samples)")
    if len(rows) < 32:
        raise ConfigurationError(f"{path}: only {len(rows)} samples")
    t = data[:, header.index("time_s")]
    dt = np.diff(t)
    step = float(np.median(dt))
    if step <= 0.0 or np.max(np.abs(dt - step)) > 0.01 * step:
        k = int(np.argmax(np.abs(dt - step)))
        raise ConfigurationError(f"{path}:{rows[k + 1][0]}: time_s is not uniformly sampled "
                                 f"(step {dt[k]:.6g} s vs median {step:.6g} s)")
    rec = RecordedExperiment(path, t, data[:, header.index("command")],
                             data[:, header.index("position_m")], 1.0 / step, metadata,
                             {h: data[:, j] for j, h in enumerate(header)
                              if h not in REQUIRED_COLUMNS})
    fs_meta = rec.meta_float("fs_hz")
    if fs_meta is None:
        return rec
    if abs(fs_meta * step - 1.0) > 1e-3:
        raise ConfigurationError(f"{path}: metadata fs_hz = {fs_meta:g} but time_s is "
                                 f"sampled at {1.0 / step:g} Hz")
    return replace(rec, fs=fs_meta)


def write_recorded_csv(path: str | Path, time_s: np.ndarray, command: np.ndarray,
                       position_m: np.ndarray, metadata: dict | None = None,
                       extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write a recorded experiment in the documented format (9 significant digits)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = {"time_s": time_s, "command": command, "position_m": position_m, **(extra or {})}
    table = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])
    lines = ["# stewart-dyn recorded experiment"]
    lines += [f"# {k} = {v}" for k, v in (metadata or {}).items()]
    lines.append(",".join(columns))
    lines += [",".join(f"{v:.9g}" for v in row) for row in table]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def identify_recorded(rec: RecordedExperiment, *, n_period: int | None = None,
                      n_settle: int | None = None, loop_gain: float | None = None,
                      direction: Direction | None = None,
                      options: FitOptions = FitOptions()) -> IdentificationResult:
    r"""Signal-compression identification of a recorded experiment.

    Parameters
    ----------
    rec : RecordedExperiment
        From :func:`read_recorded_csv`.
    n_period, n_settle : int, optional
        Period (samples) and settling periods; default from the metadata (``n_settle``
        defaults to 1).
    loop_gain : float, optional
        :math:`K` (N/m); default ``loop_gain_n_per_m`` or ``kp_v_per_m * k_sv_n_per_v``.
    direction : str, optional
        Intended direction; default the ``direction`` metadata.
    options : FitOptions
        Fit settings.

    Returns
    -------
    IdentificationResult
    """
    n_period = n_period if n_period is not None else rec.meta_int("n_period")
    if n_period is None:
        raise ConfigurationError(f"{rec.path}: the TSP period is unknown: give n_period or "
                                 f"add '# n_period = <samples>' to the file")
    n_settle = n_settle if n_settle is not None else (rec.meta_int("n_settle") or 1)
    if loop_gain is None:
        loop_gain = rec.meta_float("loop_gain_n_per_m")
    if loop_gain is None and "kp_v_per_m" in rec.metadata:
        if "k_sv_n_per_v" not in rec.metadata:
            raise ConfigurationError(f"{rec.path}: metadata kp_v_per_m needs k_sv_n_per_v "
                                     f"(or give loop_gain_n_per_m)")
        kp, k_sv = rec.meta_float("kp_v_per_m"), rec.meta_float("k_sv_n_per_v")
        assert kp is not None and k_sv is not None        # both keys are present (above)
        loop_gain = kp * k_sv
    if direction is None:      # the metadata's text, checked against DIRECTIONS by analyze
        direction = cast("Direction | None", rec.metadata.get("direction"))
    return analyze(rec.command, rec.position_m, rec.fs, n_period, n_settle,
                   loop_gain=loop_gain, direction=direction, options=options)
