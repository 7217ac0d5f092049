"""A human-readable summary of a platform model (``stewart-dyn info``)."""

from __future__ import annotations

import csv
import io
import json

import numpy as np

from .platform import Platform


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    line = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def model_summary(plat: Platform) -> str:
    """Anchors, masses, stroke, home pose and per-leg equivalent mass at home (SI units)."""
    zero = np.zeros(6)
    Mt, _, Gt = plat.leg_space_dynamics(plat.home_pose, zero)
    legs = [[f"leg{j + 1}", *(f"{x:+.4f}" for x in plat.base_anchors[j]),
             *(f"{x:+.4f}" for x in plat.platform_anchors[j]),
             f"{plat.stroke[j, 0]:.4f}", f"{plat.stroke[j, 1]:.4f}",
             f"{Mt[j, j]:.2f}", f"{Gt[j]:.1f}"] for j in range(6)]
    model = plat.model
    bodies = [[name, f"{model.inertias[i].mass:.2f}"]
              for i, name in enumerate(model.names) if model.inertias[i].mass > 0]
    out = [
        f"URDF: {plat.urdf_path}",
        f"tree: {model.njoints - 1} joints, nv = {model.nv} (6 pose + 6 x 3 leg joints)",
        "home pose q = [x, y, z, alpha, beta, gamma] (m, rad): "
        + format_pose(plat.home_pose),
        "",
        "legs: base anchor a_j (base frame, m), platform anchor b_j (platform frame, m),",
        "      stroke (m), equivalent mass diag(J^-T M J^-1) at home (kg), holding force (N)",
        _table(["leg", "a_x", "a_y", "a_z", "b_x", "b_y", "b_z", "l_min", "l_max",
                "M_eq", "U_hold"], legs),
        "",
        "bodies (mass in kg, carried by each joint; fixed links merged):",
        _table(["joint", "mass"], bodies),
        f"total moving mass: {sum(model.inertias[i].mass for i in range(1, model.njoints)):.1f} kg",
    ]
    return "\n".join(out)


FORMATS = ("text", "csv", "json")
_POSE = ("x_m", "y_m", "z_m", "alpha_rad", "beta_rad", "gamma_rad")


def _clean(x: float) -> float:
    """``x``, or 0.0 when it is round-off (``|x| < 1e-12``, e.g. -3.99e-14 m)."""
    return 0.0 if abs(x) < 1e-12 else float(x)


def format_pose(q: np.ndarray, digits: int = 6) -> str:
    """A pose as ``[x, y, z, alpha, beta, gamma]`` rounded to ``digits`` decimals, round-off
    printed as 0 (never ``-0.``)."""
    return "[" + ", ".join(f"{_clean(round(float(x), digits)) + 0.0:g}" for x in q) + "]"


def model_record(plat: Platform) -> dict:
    """What :func:`model_summary` prints, as data with the unit in every field name
    (round-off below 1e-12 written as 0)."""
    zero = np.zeros(6)
    Mt, _, Gt = plat.leg_space_dynamics(plat.home_pose, zero)
    legs = [{"leg": j + 1,
             **{f"a_{c}_m": _clean(plat.base_anchors[j][k]) for k, c in enumerate("xyz")},
             **{f"b_{c}_m": _clean(plat.platform_anchors[j][k]) for k, c in enumerate("xyz")},
             "l_min_m": float(plat.stroke[j, 0]), "l_max_m": float(plat.stroke[j, 1]),
             "m_eq_kg": float(Mt[j, j]), "u_hold_n": float(Gt[j])} for j in range(6)]
    model = plat.model
    bodies = [{"joint": name, "mass_kg": float(model.inertias[i].mass)}
              for i, name in enumerate(model.names) if model.inertias[i].mass > 0]
    return {"urdf": str(plat.urdf_path), "joints": int(model.njoints - 1), "nv": int(model.nv),
            "home_pose": dict(zip(_POSE, (_clean(x) for x in plat.home_pose))),
            "legs": legs, "bodies": bodies,
            "total_moving_mass_kg": float(sum(model.inertias[i].mass for i in range(1, model.njoints)))}


def format_summary(plat: Platform, fmt: str = "text") -> str:
    """``stewart-dyn info --format``: ``text`` (:func:`model_summary`), ``json`` (all of
    :func:`model_record`) or ``csv`` (the per-leg table: anchors, stroke, equivalent mass,
    holding force at home, one row per leg)."""
    if fmt == "text":
        return model_summary(plat)
    record = model_record(plat)
    if fmt == "json":
        return json.dumps(record, indent=2)
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(record["legs"][0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(record["legs"])
        return buf.getvalue().rstrip("\n")
    raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
