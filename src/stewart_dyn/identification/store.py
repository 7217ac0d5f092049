r"""``identification.toml``: the identified nominal model, its writer and validating loader.

Layout (SI units; every entry also loads with
:meth:`stewart_dyn.model.nominal.NominalModel.from_dict`)::

    format = "stewart-dyn identification 1"
    source = "identification (table1)"

    [conditions]             # how the experiment was run
    system = "table1"
    kp_v_per_m = 100.0       # P gain of the identification loop
    fs_hz = 100.0            # design of the TSP experiment ...
    fit_method = "frequency" # ... and of the fit
    ...

    [leg1.expansion]         # leg1..leg6 x expansion/retraction, all 12 required
    m_tl = 90.8              # M_TL (kg) = K / omega_n^2, K = kp * k_sv
    c_tl = 2034.1            # C_TL (N s/m) = 2 zeta omega_n M_TL
    k_sv = 232.45            # K_SV (N/V)
    omega_n = 16.0           # rad/s
    zeta = 0.70
    ok = true                # no quality flag raised
    flags = []               # e.g. ["model_mismatch"]
    omega_n_std = 0.04       # optional fit quality: standard errors, residuals, ...

Controller design (Eq. 18, :math:`\alpha_3` from :math:`M_{TL}`) and GA tuning read it with
:func:`load_identification`, which rejects missing cylinders, non-positive values, unknown
keys and (unless ``allow_flagged``) flagged entries, naming the file and the field.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import tomli_w

from ..core.atomic import atomic_write_text
from ..core.exceptions import ConfigurationError
from ..model.nominal import DIRECTIONS, N_LEGS, NominalModel
from .experiment import PAPER_FIELDS
from .fit import FitOptions
from .signal import ExperimentDesign
from .testsystems import TABLE1

__all__ = ["FORMAT", "IdentificationTable", "identification_kind", "load_identification",
           "write_identification_toml", "write_tables"]

FORMAT = "stewart-dyn identification 1"
_POSITIVE = {"m_tl": "kg", "c_tl": "N s/m", "k_sv": "N/V", "omega_n": "rad/s", "zeta": "-"}
_REQUIRED = (*_POSITIVE, "ok")
_OPTIONAL = {"flags", "identified", "reason", "static_gain", "omega_n_std", "zeta_std", "m_tl_std", "c_tl_std",
             "loop_gain", "rel_residual", "normalized_residual", "mean_coherence",
             "direction_fraction", "band_hz", "m_tl_per_k_sv", "c_tl_per_k_sv",
             "analog_fit_rel_residual", "f_c", "f_c_std", "f_0", "f_0_std",  # recorded axes (axis_command)
             *(f"{reading}_{name}" for reading in ("dominant_poles", "analog_fit") for name in PAPER_FIELDS)}
_CONDITIONS = {"system", "kp_v_per_m", "ramp_speed_m_s", "created", "elapsed_s", "notes",
               *ExperimentDesign().to_dict(), *(f"fit_{f.name}" for f in fields(FitOptions))}
_CONDITIONS.discard("ramp_rate_m_s")  # per direction: the sign of ramp_speed_m_s
_TOP = {"format", "source", "conditions", *(f"leg{j + 1}" for j in range(N_LEGS))}


@dataclass(frozen=True)
class IdentificationTable:
    """A validated ``identification.toml``.

    Attributes
    ----------
    path : Path
        The file read.
    nominal : NominalModel
        :math:`M_{TL}, C_{TL}, K_{SV}` per leg and direction (what controller design uses).
    omega_n, zeta : ndarray, shape (6, 2)
        Identified natural frequencies (rad/s) and damping ratios.
    ok : ndarray of bool, shape (6, 2)
        Whether each fit passed its quality checks.
    flags : dict
        ``{(j, direction): tuple of str}`` for flagged entries.
    conditions : dict
        The ``[conditions]`` table.
    """

    path: Path
    nominal: NominalModel
    omega_n: np.ndarray
    zeta: np.ndarray
    ok: np.ndarray
    flags: dict[tuple[int, str], tuple[str, ...]]
    conditions: dict


def _unknown(where: str, table: dict, allowed: set | tuple) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        raise ConfigurationError(f"{where}: unknown key(s) {', '.join(map(repr, extra))} "
                                 f"(allowed: {', '.join(sorted(allowed))})")


def _entry(path: Path, name: str, entry: object) -> dict:
    if not isinstance(entry, dict):
        raise ConfigurationError(f"{path}: missing table [{name}]")
    _unknown(f"{path}: [{name}]", entry, set(_REQUIRED) | _OPTIONAL)
    if entry.get("identified", True) is False:
        raise ConfigurationError(f"{path}: {name} was not identified ({entry.get('reason', 'no reason given')}): "
                                 "the file holds no values for it; identify a loop that the 2nd-order "
                                 "model describes (see identification/README or the fit's flags)")
    for key in _REQUIRED:
        if key not in entry:
            raise ConfigurationError(f"{path}: missing field {name}.{key}")
    for key, unit in _POSITIVE.items():
        value = entry[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigurationError(f"{path}: {name}.{key} must be a number ({unit}), "
                                     f"got {value!r}")
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigurationError(f"{path}: {name}.{key} must be finite and > 0 ({unit}), "
                                     f"got {value!r}")
    if not isinstance(entry["ok"], bool):
        raise ConfigurationError(f"{path}: {name}.ok must be true or false, got {entry['ok']!r}")
    return entry


#: What ``identification/identify_csv.py`` writes: one cylinder and direction, not a model.
_RECORD_KEYS = {"result", "metadata"}


def identification_kind(data: dict) -> str | None:
    """Which identification output the TOML tables ``data`` are, or ``None`` for neither.

    ``"identification file"``: an ``identification.toml`` (``format = FORMAT``, all 6 cylinders
    x 2 directions), what ``tune --identification`` and ``robustness --identification`` take;
    ``"single-experiment record"``: one cylinder and direction from ``identify_csv.py`` (tables
    ``[result]`` and ``[metadata]``), which no command takes as a model. A command given the
    wrong kind names it with this (scenario loader, ``tune --config``, :func:`load_identification`).
    """
    if data.get("format") == FORMAT or (isinstance(data.get("leg1"), dict) and "conditions" in data):
        return "identification file"
    if _RECORD_KEYS <= set(data) and "format" not in data:
        return "single-experiment record"
    return None


def _reject_record(path: Path, data: dict) -> None:
    if identification_kind(data) == "single-experiment record":
        raise ConfigurationError(
            f"{path} is a single-experiment record (one cylinder and direction, from identify_csv.py), "
            f"not an identification file: the nominal model needs all 6 cylinders x 2 directions in one "
            f"file with format = {FORMAT!r} (written by stewart-dyn reproduce as identification.toml, "
            f"or by identification/identify_platform.py)")


def load_identification(path: str | Path, *, allow_flagged: bool = False
                        ) -> IdentificationTable:
    """Read and validate ``identification.toml``.

    Parameters
    ----------
    path : path
        The file.
    allow_flagged : bool
        Accept entries whose fit was flagged (``ok = false``); by default they are an
        error, so that a doubtful identification never reaches controller design silently.

    Returns
    -------
    IdentificationTable

    Raises
    ------
    ConfigurationError
        Missing file, TOML syntax error, wrong ``format``, missing leg/direction/field,
        non-positive or non-numeric value, unknown key, flagged entry.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigurationError(f"identification file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None
    _reject_record(path, data)
    _unknown(f"{path}: top level", data, _TOP)
    if data.get("format") != FORMAT:
        raise ConfigurationError(f"{path}: field 'format' must be {FORMAT!r}, got "
                                 f"{data.get('format')!r}")
    conditions = data.get("conditions", {})
    if not isinstance(conditions, dict):
        raise ConfigurationError(f"{path}: [conditions] must be a table")
    _unknown(f"{path}: [conditions]", conditions, _CONDITIONS)
    tables = {k: np.zeros((N_LEGS, 2)) for k in ("omega_n", "zeta", "ok")}
    flags: dict[tuple[int, str], tuple[str, ...]] = {}
    for j in range(N_LEGS):
        leg = data.get(f"leg{j + 1}")
        if not isinstance(leg, dict):
            raise ConfigurationError(f"{path}: missing table [leg{j + 1}] (all 6 cylinders "
                                     f"are required)")
        _unknown(f"{path}: [leg{j + 1}]", leg, DIRECTIONS)
        for k, d in enumerate(DIRECTIONS):
            name = f"leg{j + 1}.{d}"
            entry = _entry(path, name, leg.get(d))
            for key in tables:
                tables[key][j, k] = entry[key]
            if not entry["ok"]:
                flags[(j, d)] = tuple(entry.get("flags", ()))
                if not allow_flagged:
                    raise ConfigurationError(
                        f"{path}: {name} is flagged ({', '.join(flags[(j, d)]) or 'ok = false'}"
                        f"): re-run the identification or load with allow_flagged=True")
    nominal = NominalModel.from_dict(data, where=str(path))
    return IdentificationTable(path, nominal, tables["omega_n"], tables["zeta"],
                               tables["ok"].astype(bool), flags, conditions)


def write_identification_toml(content: dict, path: str | Path) -> Path:
    """Write ``content`` (e.g. :meth:`PlatformIdentification.to_toml_dict`) as TOML."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, tomli_w.dumps(content))


def _rows(pid, reference) -> list[dict]:
    rows = []
    for (j, d), r in sorted(pid.results.items()):
        f, p = r.fit, r.physical
        if r.not_identified:
            rows.append({"leg": j + 1, "direction": d, "identified": False,
                         "reason": r.not_identified, "ok": False, "flags": " ".join(r.flags)})
            continue
        row = {"leg": j + 1, "direction": d, "identified": True, "reason": "",
               "omega_n_rad_s": f.omega_n, "zeta": f.zeta,
               "m_tl_kg": p.m_tl if p else np.nan, "c_tl_n_s_m": p.c_tl if p else np.nan,
               "omega_n_std": f.omega_n_std, "zeta_std": f.zeta_std,
               "m_tl_std": p.m_tl_std if p else np.nan, "c_tl_std": p.c_tl_std if p else np.nan,
               "static_gain": f.gain, "rel_residual": f.rel_residual,
               "normalized_residual": f.normalized_residual, "mean_coherence": f.mean_coherence,
               "ok": r.ok, "flags": " ".join(r.flags)}
        if p:
            k_sv = float(pid.k_sv[j, DIRECTIONS.index(d)])
            row.update(m_tl_per_k_sv=p.m_tl / k_sv, c_tl_per_k_sv=p.c_tl / k_sv)
            readings = r.paper_definition()
            for reading, model in readings.items():
                row.update({f"{reading}_{name}": getattr(model, name) for name in PAPER_FIELDS})
            if "analog_fit" in readings:
                row["analog_fit_rel_residual"] = readings["analog_fit"].rel_residual
        if reference is not None and (j + 1, d) in reference:
            ref = reference[(j + 1, d)]
            for key, value in zip(("omega_n", "zeta", "m_tl", "c_tl"), ref):
                row[f"ref_{key}"] = value
            for key, value, est in zip(("omega_n", "zeta", "m_tl", "c_tl"), ref,
                                       (f.omega_n, f.zeta, row["m_tl_kg"], row["c_tl_n_s_m"])):
                row[f"err_{key}_pct"] = 100.0 * (est / value - 1.0)
        rows.append(row)
    return rows


_TABLE_NOTE = (
    "Ours: (omega_n, zeta) of the open-loop plant omega_n^2/(s(s + 2 zeta omega_n)) fitted inside the "
    "sampled P loop with its delay (the identification's fit_loop, fit_delay); M_TL = K/omega_n^2, "
    "C_TL = 2 zeta omega_n M_TL, K = Kp K_SV. Paper's (closed-loop) definition: an analog 2nd-order "
    "model of the closed-loop response read as M s^2 + C s + K, from the dominant closed-loop poles of "
    "our fitted loop or from a direct analog fit without delay (identification.closed_loop), with its "
    "relative residual (ours: the rel_residual of the csv).",
    "",
    "K_SV on the experiment plant rests on an assumed C_A = 2000 N s/m (NominalCylinder.from_servo), and "
    "the valve's main-stage pole (22 1/s) was chosen so that the loop matches Table 1: C_TL/M_TL near "
    "22 1/s is therefore built in by those choices, not measured. M_TL/K_SV and C_TL/K_SV do not depend on C_A.",
    "")


def _cells(row: dict, keys: tuple[str, ...], formats: tuple[str, ...]) -> str:
    if any(k not in row for k in keys):
        return "-"
    return ", ".join(format(row[k], f) for k, f in zip(keys, formats))


def _printed(row: dict) -> str:
    """The paper's Table 1 entry of the row's cylinder (its definition: closed loop)."""
    w, z, m, c = TABLE1[(row["leg"], row["direction"])]
    return f"{w:.2f}, {z:.3f}; {m:.1f}, {c:.1f}"


def _reading(row: dict, reading: str) -> str:
    """``omega, zeta; M, C`` of one closed-loop reading, ``-`` if absent."""
    keys = tuple(f"{reading}_{n}" for n in PAPER_FIELDS)
    if any(k not in row for k in keys):
        return "-"
    text = f"{row[keys[0]]:.2f}, {row[keys[1]]:.3f}; {row[keys[2]]:.1f}, {row[keys[3]]:.1f}"
    residual = row.get(f"{reading}_rel_residual")
    return text if residual is None else f"{text} (res. {100 * residual:.1f} %)"


def write_tables(pid, out_dir: str | Path,
                 reference: dict[tuple[int, str], tuple[float, float, float, float]] | None = None
                 ) -> dict[str, Path]:
    """Write ``table1.csv`` and ``table1.md`` (and ``comparison.md`` with a reference)."""
    out = Path(out_dir)
    rows = _rows(pid, reference)
    csv_path = out / "table1.csv"
    buf = io.StringIO(newline="")
    names = list(dict.fromkeys(k for row in rows for k in row))
    writer = csv.DictWriter(buf, fieldnames=names, restval="")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                         for k, v in row.items()})
    atomic_write_text(csv_path, buf.getvalue())
    lines = [f"Estimation results, {pid.system} (cf. the paper's Table 1)", "", *_TABLE_NOTE,
             "| Cylinder No. | Direction | ours: omega_n (rad/s), zeta | ours: M_TL (kg), C_TL (N s/m) "
             "| M_TL/K_SV (V s^2/m), C_TL/K_SV (V s/m) | paper's definition, dominant poles: omega_n, zeta; M_TL, C_TL "
             "| paper's definition, analog fit: omega_n, zeta; M_TL, C_TL | the paper's Table 1 (printed) | fit |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        if not row["identified"]:
            lines.append(f"| {row['leg']} | {row['direction']} | not identified ({row['reason']}) | - | - | - "
                         f"| - | {_printed(row)} | {row['flags']} |")
            continue
        verdict = "ok" if row["ok"] else row["flags"]
        lines.append(f"| {row['leg']} | {row['direction']} | {row['omega_n_rad_s']:.2f}, "
                     f"{row['zeta']:.3f} | {row['m_tl_kg']:.1f}, {row['c_tl_n_s_m']:.1f} | "
                     f"{_cells(row, ('m_tl_per_k_sv', 'c_tl_per_k_sv'), ('.4g', '.4g'))} | "
                     f"{_reading(row, 'dominant_poles')} | {_reading(row, 'analog_fit')} | {_printed(row)} "
                     f"| {verdict} |")
    md_path = out / "table1.md"
    atomic_write_text(md_path, "\n".join(lines) + "\n")
    files = {"table_csv": csv_path, "table_md": md_path}
    if reference is not None:
        lines = ["Identified vs reference (error in %)", "",
                 "| leg | dir | omega_n ref / id / err | zeta ref / id / err | "
                 "M_TL ref / id / err | C_TL ref / id / err |", "|---|---|---|---|---|---|"]
        for row in rows:
            if not row["identified"]:
                lines.append(f"| {row['leg']} | {row['direction']} | not identified ({row['reason']}) "
                             "| - | - | - |")
                continue
            cells = [f"{row['ref_' + k]:.4g} / {row[c]:.4g} / {row['err_' + k + '_pct']:+.2f}"
                     for k, c in (("omega_n", "omega_n_rad_s"), ("zeta", "zeta"),
                                  ("m_tl", "m_tl_kg"), ("c_tl", "c_tl_n_s_m"))]
            lines.append(f"| {row['leg']} | {row['direction']} | " + " | ".join(cells) + " |")
        files["comparison"] = out / "comparison.md"
        atomic_write_text(files["comparison"], "\n".join(lines) + "\n")
    return files
