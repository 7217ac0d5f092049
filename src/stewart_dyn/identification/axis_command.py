r"""``stewart-dyn identify``: one axis from its own recordings, and a 12-recording campaign.

Pipeline: :func:`~.recordings.read_recording` -> :func:`identify_axis` (inverse-dynamics least
squares, :mod:`.axis_fit`, then output error, :mod:`.axis_sim`) -> ``axis.toml`` (every
quantity with its unit and standard deviation), ``axis.png`` (fit and validation) and, for a
campaign (``--campaign 'runs/leg{leg}_{direction}.csv'``: 6 legs x expansion/retraction) or
``--all-legs``, an ``identification.toml`` that
:func:`~stewart_dyn.identification.load_identification` (and so ``tune``, ``robustness``,
``reproduce``) accepts, with

.. math::

    M_{TL} = m,\quad C_{TL} = c,\quad K_{SV} = k,\quad
    \omega_n = \sqrt{K_p k/m},\quad \zeta = \frac{c}{2\sqrt{K_p k\,m}}

(:math:`\omega_n, \zeta` those of the P loop of gain :math:`K_p`, ``--design-gain``; without
``--input-gain`` :math:`k = 1`: the entries are per unit gain, which leaves the ratios
:math:`M_{TL}/K_{SV}, C_{TL}/K_{SV}` that the controller uses unchanged).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np
import tomli_w

from ..core.atomic import atomic_write_text, writable_folder
from ..core.exceptions import ConfigurationError, IdentificationError
from ..core.outlock import output_lock
from ..model.nominal import DIRECTIONS, N_LEGS
from ..core.options import Direction
from .axis_fit import NAMES, AxisFit, fit_inverse_dynamics, units
from .axis_plots import plot_axis
from .axis_sim import Controller, Validation, controller_input, fit_output_error, parse_controller, validate
from .recordings import AxisRecording, parse_columns, read_recording
from .store import FORMAT

__all__ = ["AXIS_FORMAT", "AxisIdentification", "axis_toml",
           "identification_entry", "identify_axis", "input_signal", "run_identify"]

AXIS_FORMAT = "stewart-dyn axis identification 1"
#: Relative difference of m or c between the two methods above which the result is flagged
#: ``methods_disagree`` (the inverse dynamics sees unmodelled dynamics that the output error
#: absorbs differently).
DISAGREE = 0.25


@dataclass(frozen=True)
class AxisIdentification:
    """Both methods' results on one recording; ``best`` is the output error when it ran."""

    recording: AxisRecording
    force: np.ndarray
    controller: Controller | None
    inverse: AxisFit
    output: AxisFit | None

    @property
    def best(self) -> AxisFit:
        """The output-error fit if run, else the inverse-dynamics one."""
        return self.output if self.output is not None else self.inverse


def input_signal(rec: AxisRecording, controller: Controller | None) -> np.ndarray:
    """The recorded input, else the controller's output rebuilt from reference and position."""
    if rec.input is not None:
        return rec.input
    if controller is None or rec.reference is None:
        raise ConfigurationError(f"{rec.source}: no input column: give the closed loop's controller "
                                 "(--controller p:KP or pd:KP,KD) and a reference column")
    return controller_input(controller, rec.reference, rec.position, rec.dt)


def identify_axis(rec: AxisRecording, *, input_gain: float | None = None,
                  controller: Controller | None = None, method: str = "both", max_delay: int = 3,
                  delay: int | None = None, cutoff_hz: float | None = None,
                  derivative: str = "spectral") -> AxisIdentification:
    """Inverse dynamics, then (``method="both"``) output error: closed loop when a controller
    and a reference are known, else open-loop segments driven by the recorded input.

    The input delay, unless given, is chosen among ``0..max_delay`` samples: with
    ``method="both"`` by the position residual of the simulation (:func:`~.axis_sim.validate`)
    with each delay's least-squares parameters (an unmodelled lag or friction can lower the
    force residual of a wrong delay); with ``"inverse"`` by the least-squares residual. When
    the two methods' :math:`m` or :math:`c` differ by more than :data:`DISAGREE`, the output
    error's result is flagged ``methods_disagree``."""
    if input_gain is not None and not (math.isfinite(input_gain) and input_gain > 0):
        raise ConfigurationError(f"--input-gain must be finite and > 0 (N per input unit), got {input_gain!r}")
    if method not in ("both", "inverse"):
        raise ConfigurationError(f"method must be 'both' or 'inverse', got {method!r}")
    force = input_signal(rec, controller)
    loop = controller if rec.reference is not None else None

    def least_squares(d: int | None) -> AxisFit:
        return fit_inverse_dynamics(rec, force, input_gain=input_gain, max_delay=max_delay, delay=d,
                                    cutoff_hz=cutoff_hz, derivative=derivative)

    if method == "inverse":
        return AxisIdentification(rec, force, loop, least_squares(delay), None)
    candidates = range(max_delay + 1) if delay is None else (int(delay),)
    scored: list[tuple[float, AxisFit]] = []
    error: IdentificationError | None = None
    for d in candidates:
        try:
            first = least_squares(d)
            scored.append((validate(first, rec, force, controller=loop).position_rms, first))
        except IdentificationError as exc:        # a delay the data reject
            error = exc
    if not scored:
        assert error is not None
        raise error
    first = min(scored, key=lambda item: item[0])[1]
    second = fit_output_error(rec, first, force, controller=loop)
    apart = [n for n in ("m", "c") if abs(second.theta[n] / first.theta[n] - 1.0) > DISAGREE]
    if apart:                   # dynamics outside the model (e.g. a valve's lag) or a poor record
        second = replace(second, flags=(*second.flags, "methods_disagree"))
    return AxisIdentification(rec, force, loop, first, second)


def _quantities(fit: AxisFit) -> dict:
    u = units(fit.per_unit_gain)
    out: dict[str, object] = {"condition_number": fit.cond, "relative_residual": fit.rel_residual,
                              "rows": fit.n_used}
    for name in NAMES:
        out[name] = {"value": fit.theta[name], "std": fit.std[name], "unit": u[name]}
    return out


def axis_toml(ident: AxisIdentification, validation: Validation | None, columns: dict[str, str]) -> dict:
    """The content of ``axis.toml`` (module docstring of :mod:`.axis_command`)."""
    rec, fit = ident.recording, ident.inverse
    gain = "per unit input gain: m/k, c/k, f_c/k, f_0/k (give --input-gain K for SI values)" \
        if fit.per_unit_gain else f"input gain k = {fit.input_gain} N per input unit"
    content: dict = {
        "format": AXIS_FORMAT, "model": "m x'' + c x' + f_c sign(x') + f_0 = k u(t - d Ts)", "values": gain,
        "recording": {"source": rec.source, "samples": rec.n, "sample_rate_hz": 1.0 / rec.dt,
                      "columns": columns, "flags": list(fit.flags),
                      "controller": "none" if ident.controller is None else
                      f"kp = {ident.controller.kp}, kd = {ident.controller.kd}, u0 = {ident.controller.u0}"},
        "preprocessing": {"cutoff_hz": fit.cutoff_hz, "auto_cutoff_hz": fit.notes["auto_cutoff_hz"],
                          "cutoff_rule": "highest frequency where the position PSD exceeds 10x its noise "
                                         "floor (median over 0.6-1 Nyquist), clipped to [4 df, 0.4 Nyquist]",
                          "decimation": fit.decimation, "v_min_m_s": fit.v_min,
                          "delay_samples": fit.delay_samples, "delay_s": fit.delay_samples * rec.dt},
        "inverse_dynamics": _quantities(fit)}
    if ident.output is not None:
        content["output_error"] = _quantities(ident.output)
    if validation is not None:
        content["validation"] = {"source": validation.source, "position_rms_m": validation.position_rms,
                                 "position_fit": validation.position_fit,
                                 "force_relative_error": validation.force_rel_error}
    return content


def identification_entry(fit: AxisFit, design_gain: float) -> dict:
    """One ``[legN.direction]`` table of ``identification.toml`` (module docstring)."""
    k = 1.0 if fit.input_gain is None else fit.input_gain
    m, c = fit.theta["m"], fit.theta["c"]
    if not (m > 0 and c > 0):
        raise ConfigurationError(f"identified m = {m:.4g}, c = {c:.4g}: both must be > 0 for the "
                                 "controller design (identification.toml)")
    stiffness = design_gain * k
    bad = [f for f in fit.flags if f != "one_direction"]
    return {"m_tl": m, "c_tl": c, "k_sv": k, "omega_n": math.sqrt(stiffness / m),
            "zeta": c / (2.0 * math.sqrt(stiffness * m)), "ok": not bad, "flags": list(fit.flags),
            "m_tl_std": fit.std["m"], "c_tl_std": fit.std["c"], "f_c": fit.theta["f_c"],
            "f_c_std": fit.std["f_c"], "f_0": fit.theta["f_0"], "f_0_std": fit.std["f_0"],
            "rel_residual": fit.rel_residual, "m_tl_per_k_sv": m / k, "c_tl_per_k_sv": c / k}


def identification_toml(entries: Mapping[tuple[int, Direction], dict], design_gain: float, notes: str) -> dict:
    """``identification.toml`` content from 12 entries ``{(leg 1..6, direction): entry}``."""
    content: dict = {"format": FORMAT, "source": "identification (recorded axes)",
                     "conditions": {"system": "recorded", "kp_v_per_m": design_gain, "notes": notes,
                                    "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}}
    for j in range(1, N_LEGS + 1):
        content[f"leg{j}"] = {d: entries[(j, d)] for d in DIRECTIONS}
    return content


def _one(path: Path, args: argparse.Namespace, columns: dict[str, str], out: Path, stem: str
         ) -> AxisIdentification:
    ctrl = parse_controller(args.controller, args.input_limit)
    rec = read_recording(path, columns, position_unit=args.position_unit)
    ident = identify_axis(rec, input_gain=args.input_gain, controller=ctrl, method=args.method,
                          max_delay=args.max_delay, delay=args.delay, cutoff_hz=args.cutoff,
                          derivative=args.derivative)
    print(f"{path}: {rec.n} samples at {1 / rec.dt:g} Hz")
    print(ident.inverse.summary())
    if ident.output is not None:
        print(ident.output.summary())
    own = validate(ident.best, rec, ident.force, controller=ident.controller)
    check = None
    if args.validate is not None:
        other = read_recording(args.validate, columns, position_unit=args.position_unit)
        check = validate(ident.best, other, input_signal(other, ctrl),
                         controller=ctrl if other.reference is not None else None)
        print(f"validation on {args.validate}: position RMS error {1e3 * check.position_rms:.4g} mm, "
              f"fit {100 * check.position_fit:.1f} %, force relative error {100 * check.force_rel_error:.1f} %")
    toml_path = atomic_write_text(out / f"{stem}.toml", tomli_w.dumps(axis_toml(ident, check, columns)))
    png = plot_axis(own, check, out / f"{stem}.png", per_unit_gain=ident.best.per_unit_gain, title=str(path))
    print(f"wrote {toml_path}\nwrote {png}")
    return ident


def run_identify(args: argparse.Namespace) -> int:
    """Run ``stewart-dyn identify`` (exit 0; 1 when a fit is flagged)."""
    columns = parse_columns(args.columns)
    if (args.recording is None) == (args.campaign is None):
        raise ConfigurationError("give either one RECORDING or --campaign PATTERN")
    out = writable_folder(args.out)
    with output_lock(out, "stewart-dyn identify"):      # one writer per --out folder
        return _identify_into(args, columns, out)


def _identify_into(args: argparse.Namespace, columns: dict[str, str], out: Path) -> int:
    """The body of :func:`run_identify`, ``out`` checked and locked."""
    if args.campaign is None:
        ident = _one(args.recording, args, columns, out, "axis")
        flags = [f for f in ident.best.flags if f != "one_direction"]
        if args.all_legs:
            entry = identification_entry(ident.best, args.design_gain)
            entries = {(j, d): entry for j in range(1, N_LEGS + 1) for d in DIRECTIONS}
            path = atomic_write_text(out / "identification.toml", tomli_w.dumps(identification_toml(
                entries, args.design_gain, f"one axis ({args.recording}) for every leg and direction")))
            print(f"wrote {path}")
        return 1 if flags else 0
    if "{leg}" not in args.campaign or "{direction}" not in args.campaign:
        raise ConfigurationError(f"--campaign {args.campaign!r} must contain {{leg}} and {{direction}}")
    found: dict[tuple[int, Direction], dict] = {}
    flagged = False
    for j in range(1, N_LEGS + 1):
        for d in DIRECTIONS:
            path = Path(args.campaign.format(leg=j, direction=d))
            ident = _one(path, args, columns, out, f"leg{j}_{d}")
            found[(j, d)] = identification_entry(ident.best, args.design_gain)
            flagged |= not found[(j, d)]["ok"]
    path = atomic_write_text(out / "identification.toml", tomli_w.dumps(identification_toml(
        found, args.design_gain, f"campaign {args.campaign}")))
    print(f"wrote {path}")
    return 1 if flagged else 0
