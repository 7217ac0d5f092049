r"""``stewart-dyn identify-payload RECORDING --out DIR``: a recording in, the payload out.

Recording formats (SI units, uniformly sampled):

* ``.npz`` with arrays ``t`` (T,) s, ``q`` (T, 6) the pose ``[x, y, z, alpha, beta, gamma]``
  (m, rad; fixed-axis Euler angles, :mod:`stewart_dyn.model.rotations`) and either
  ``leg_forces`` (T, 6) N or the chamber pressures ``p_a``, ``p_b`` (T, 6) Pa;
* ``.csv`` with a header naming the columns ``t, x, y, z, alpha, beta, gamma`` and either
  ``f1 .. f6`` (N) or ``p_a1 .. p_a6, p_b1 .. p_b6`` (Pa).

With pressures the leg force is :math:`p_A A_A - p_B A_B` less the nominal seal friction
of the ``--valve`` preset's cylinder (:func:`~stewart_dyn.identification.payload_validation.identify_from_recording`).
With ``--friction identified`` the per-leg Coulomb and viscous friction multipliers are
estimated with the payload instead. Writes ``DIR/payload.toml``: each of the 10 inertial
parameters with its unit in its name and its standard deviation beside it, the mass, centre
of mass, inertia about it, the fit's condition number, rank, residual (and the friction
multipliers), and ``[split]``: :math:`M_{TL}` (kg) per leg of the
Eq. 25 split before and after the payload update (:func:`~stewart_dyn.identification.payload.payload_model`).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import tomli_w

from ..core.atomic import atomic_write_text
from ..core.exceptions import InputError
from ..hydraulics import NominalCylinder
from ..hydraulics.valves import valve_preset
from ..model.platform import Platform
from ..model.split import linear_split
from ..model.symbolic import build_symbolic_model
from .payload import PayloadEstimate, payload_model
from .payload_validation import identify_from_recording

POSE_COLUMNS = ("x", "y", "z", "alpha", "beta", "gamma")


def _csv_arrays(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise InputError(f"{path}: no data rows under the header")
    names = set(rows[0])

    def cols(keys: list[str]) -> np.ndarray:
        missing = [k for k in keys if k not in names]
        if missing:
            raise InputError(f"{path}: missing column(s) {missing}; the header has {sorted(names)}")
        try:
            return np.array([[float(r[k]) for k in keys] for r in rows])
        except ValueError as exc:
            raise InputError(f"{path}: a value is not a number: {exc}") from None

    out = {"t": cols(["t"])[:, 0], "q": cols(list(POSE_COLUMNS))}
    if "f1" in names:
        out["leg_forces"] = cols([f"f{j}" for j in range(1, 7)])
    else:
        out["p_a"], out["p_b"] = (cols([f"{p}{j}" for j in range(1, 7)]) for p in ("p_a", "p_b"))
    return out


def read_payload_recording(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a recording file (module docstring): ``t, q`` and ``leg_forces`` or
    ``p_a, p_b``. InputError names the file and what is missing."""
    path = Path(path)
    if path.suffix == ".npz":
        with np.load(path) as data:
            arrays = {k: np.asarray(data[k], float) for k in data.files}
    elif path.suffix == ".csv":
        arrays = _csv_arrays(path)
    else:
        raise InputError(f"{path}: a recording must be .npz or .csv, got {path.suffix!r}")
    need = ["t", "q"] + (["leg_forces"] if "leg_forces" in arrays else ["p_a", "p_b"])
    missing = [k for k in need if k not in arrays]
    if missing:
        raise InputError(f"{path}: missing {missing}; a recording has t, q and leg_forces or p_a, p_b")
    return {k: arrays[k] for k in need}


def payload_report(plat: Platform, estimate: PayloadEstimate, cylinder: NominalCylinder) -> dict:
    """``payload.toml``'s content (module docstring)."""
    before = linear_split(plat, build_symbolic_model(plat), cylinder).nominal.m_tl[:, 0]
    after = payload_model(plat, estimate.parameters, cylinder)[2].nominal.m_tl[:, 0]
    figures = estimate.as_dict()
    fit = {k: figures.pop(k) for k in ("condition", "condition_raw", "rank", "relative_residual", "samples")}
    fit["residual_correlation"] = estimate.correlation
    fit.update({f"{name}": value for name, (value, _) in estimate.extra.items()})
    fit.update({f"{name}_std": std for name, (_, std) in estimate.extra.items()})
    return {"payload": {**figures, "com_m": estimate.com.tolist(),
                        "inertia_about_com_kg_m2": np.asarray(estimate.inertia.inertia).tolist()},
            "fit": {**fit, "rank": int(fit["rank"]), "samples": int(fit["samples"])},
            "split": {"m_tl_before_kg": before.tolist(), "m_tl_after_kg": after.tolist()}}


def run_identify_payload(args: argparse.Namespace) -> int:
    """Run ``identify-payload``: read, identify, write ``DIR/payload.toml``, print a summary."""
    plat = Platform.from_urdf(args.urdf)
    hyd = valve_preset(args.valve)
    rec = read_payload_recording(args.recording)
    if "p_a" in rec:
        rec = {"t": rec["t"], "q": rec["q"],
               "hydraulic_forces": rec["p_a"] * hyd.piston_area - rec["p_b"] * hyd.annulus_area}
    est = identify_from_recording(plat, rec, cutoff=args.cutoff, hydraulics=hyd, min_leg_speed=args.min_leg_speed,
                                  friction=args.friction)
    path = Path(args.out) / "payload.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, tomli_w.dumps(payload_report(plat, est, NominalCylinder.from_servo(hyd))))
    print(f"payload: mass {est.mass:.3f} +- {est.std[0]:.3f} kg, centre of mass {np.round(est.com, 4).tolist()} m, "
          f"condition {est.condition_raw:.3g} (equilibrated {est.condition:.3g}), residual "
          f"{est.relative_residual:.3g}; wrote {path}")
    return 0


__all__ = ["POSE_COLUMNS", "read_payload_recording", "payload_report",
           "run_identify_payload"]
