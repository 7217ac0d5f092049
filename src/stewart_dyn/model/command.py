"""The runners of ``stewart-dyn info``, ``split`` and ``export-mjcf`` (their options are in
:mod:`stewart_dyn.cli`); imported only when one of them runs, not for ``--help``."""

from __future__ import annotations

import argparse

from ..hydraulics import NominalCylinder
from .info import format_summary
from .mjcf import export_mjcf
from .platform import Platform
from .split import IDENTIFICATION_GAIN, format_csv, format_json, format_table, linear_split
from .symbolic import build_symbolic_model


def run_info(args: argparse.Namespace) -> int:
    """``stewart-dyn info``: the platform model summary in ``args.format``."""
    print(format_summary(Platform.from_urdf(args.urdf), args.format))
    return 0


def run_export_mjcf(args: argparse.Namespace) -> int:
    """``stewart-dyn export-mjcf``: write the platform as MuJoCo MJCF to ``args.output``."""
    path = export_mjcf(Platform.from_urdf(args.urdf), args.output, timestep=args.timestep)
    print(f"wrote {path} (MuJoCo MJCF: free platform, 6 U-P legs with the stroke as joint limits, "
          "6 connect constraints, motors = leg forces in N)")
    return 0


def run_split(args: argparse.Namespace) -> int:
    """``stewart-dyn split``: the Eq. 25 nominal split at the home pose, as a table, CSV or JSON."""
    plat = Platform.from_urdf(args.urdf)
    split = linear_split(plat, build_symbolic_model(plat), NominalCylinder())
    gain = IDENTIFICATION_GAIN if args.gain is None else args.gain
    rows = split.table(gain)
    if args.format == "csv":
        print(format_csv(rows, gain))
    elif args.format == "json":
        print(format_json(rows, gain))
    else:
        print(f"Eq. 25 split at the home pose; omega_n, zeta of a P loop with Kp = {gain} V/m")
        print(format_table(rows))
    return 0
