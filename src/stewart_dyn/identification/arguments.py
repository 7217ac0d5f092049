"""The options of ``stewart-dyn identify`` and ``stewart-dyn identify-payload``, importable without
scipy, CasADi or Pinocchio (the command line's help and argument errors); the commands run in
:mod:`.axis_command` and :mod:`.payload_cli`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..core.lazy import Deferred
from ..core.validate import int_range, positive_float

#: P gain (input units per m) for omega_n, zeta in identification.toml (the split's gain).
DESIGN_GAIN = 256.0
#: How :func:`~.payload_validation.identify_from_recording` treats the seal friction of a
#: pressure recording.
FRICTION_MODES = ("nominal", "identified")


def add_identify_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``stewart-dyn identify`` (units in the help)."""
    parser.add_argument("recording", nargs="?", type=Path, help="CSV or MATLAB .mat recording of one axis")
    parser.add_argument("--columns", default=None, metavar="ROLE=NAME,...",
                        help="names in the file: time=NAME (s), position=NAME (m, or --position-unit), "
                             "input=NAME (the drive's input, any unit), reference=NAME (position set-point, "
                             "same unit as position); default names time_s, position_m, input/valve_v, command")
    parser.add_argument("--position-unit", choices=("m", "mm"), default="m",
                        help="unit of position and reference in the file (default: m)")
    parser.add_argument("--input-gain", type=positive_float("--input-gain", "N per input unit"), default=None, metavar="K",
                        help="k, N per unit of the input (a drive's force constant, or K_SV in N/V); "
                             "default: none, the results are per unit gain (m/k, c/k, f_c/k, f_0/k)")
    parser.add_argument("--controller", default=None, metavar="SPEC",
                        help="the closed loop's controller, p:KP[,U0] or pd:KP,KD[,U0] (KP input units/m, "
                             "KD input units/(m/s)): rebuilds the input when there is no input column and "
                             "simulates the loop for the output-error fit (default: none, open loop)")
    parser.add_argument("--input-limit", type=positive_float("--input-limit", "input units"), default=None, metavar="U",
                        help="the controller's output limit (input units) (default: none)")
    parser.add_argument("--validate", type=Path, default=None, metavar="OTHER",
                        help="a second recording (same columns) to validate the model on")
    parser.add_argument("--method", choices=("both", "inverse"), default="both",
                        help="both: inverse dynamics then output error (default); inverse: least squares only")
    parser.add_argument("--cutoff", type=positive_float("--cutoff", "Hz"), default=None, metavar="HZ",
                        help="low-pass cut-off (Hz) (default: chosen from the data's noise floor)")
    parser.add_argument("--derivative", choices=("spectral", "central"), default="spectral",
                        help="derivatives of the filtered position: spectral (exact in the band, default) "
                             "or central differences (whose gain is 6 %% low at fs/10)")
    parser.add_argument("--max-delay", type=int_range("--max-delay", 0, 100), default=3, metavar="N",
                        help="largest input delay tried, samples (default: 3)")
    parser.add_argument("--delay", type=int_range("--delay", 0, 100), default=None, metavar="N",
                        help="known input delay, samples (default: the best of 0..--max-delay by the "
                             "output-error position residual)")
    parser.add_argument("--campaign", default=None, metavar="PATTERN",
                        help="12 recordings named by a pattern with {leg} (1..6) and {direction} "
                             "(expansion/retraction), e.g. 'runs/leg{leg}_{direction}.mat': writes "
                             "identification.toml for tune/robustness/reproduce")
    parser.add_argument("--all-legs", action="store_true",
                        help="also write identification.toml with this one axis for all 12 entries")
    parser.add_argument("--design-gain", type=positive_float("--design-gain", "input units/m"), default=DESIGN_GAIN, metavar="KP",
                        help=f"P gain (input units/m) for omega_n, zeta in identification.toml (default: {DESIGN_GAIN:g})")
    parser.add_argument("--out", type=Path, default=Path("results") / "identify", metavar="DIR",
                        help="output folder (default: results/identify in the working directory)")


def add_identify_payload(sub) -> None:
    """The ``identify-payload`` sub-command on the ``stewart-dyn`` parser's ``sub``."""
    ip = sub.add_parser("identify-payload", help="the payload's mass, centre of mass and inertia from a "
                        "recording of poses and leg forces (or chamber pressures)")
    ip.add_argument("recording", metavar="RECORDING", help=".npz or .csv: t (s), pose x y z (m) alpha beta "
                    "gamma (rad), leg forces f1..f6 (N) or pressures p_a1..6, p_b1..6 (Pa)")
    ip.add_argument("--cutoff", type=float, required=True, metavar="HZ",
                    help="low-pass cut-off of the pose before differentiation (Hz); rule: three times "
                         "the highest excited frequency (SumOfSines.cutoff)")
    ip.add_argument("--valve", choices=("proportional", "servo"), default="proportional",
                    help="cylinder preset for the areas and seal friction with pressures (default proportional)")
    ip.add_argument("--friction", choices=FRICTION_MODES, default="identified",
                    help="with pressures: identify each leg's Coulomb and viscous friction multipliers "
                         "with the payload (identified, default) or subtract the preset's nominal friction")
    ip.add_argument("--min-leg-speed", type=float, default=None, metavar="M_S",
                    help="leave out samples with a leg slower than this (m/s; default: the friction's "
                         "Stribeck velocity with pressures, else 0)")
    ip.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    ip.add_argument("--out", default=str(Path("results") / "payload"), metavar="DIR",
                    help="output folder (default: results/payload)")
    ip.set_defaults(func=Deferred("stewart_dyn.identification.payload_cli", "run_identify_payload"))
