"""The ``stewart-dyn`` command line."""

from __future__ import annotations

import argparse
import sys

from .exceptions import StewartDynError


def _cmd_info(args: argparse.Namespace) -> int:
    from .info import model_summary
    from .platform import Platform
    print(model_summary(Platform.from_urdf(args.urdf)))
    return 0


def _cmd_export_mjcf(args: argparse.Namespace) -> int:
    from .mjcf import export_mjcf
    from .platform import Platform
    path = export_mjcf(Platform.from_urdf(args.urdf), args.output, timestep=args.timestep)
    print(f"wrote {path} (MuJoCo MJCF: free platform, 6 U-P legs, 6 connect constraints, "
          "motors = leg forces in N)")
    return 0


def _cmd_split(args: argparse.Namespace) -> int:
    from .hydraulics import NominalCylinder
    from .platform import Platform
    from .split import IDENTIFICATION_GAIN, format_table, linear_split
    from .symbolic import build_symbolic_model
    plat = Platform.from_urdf(args.urdf)
    split = linear_split(plat, build_symbolic_model(plat), NominalCylinder())
    gain = IDENTIFICATION_GAIN if args.gain is None else args.gain
    print(f"Eq. 25 split at the home pose; omega_n, zeta of a P loop with Kp = {gain} V/m")
    print(format_table(split.table(gain)))
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import run
    run(args.out, args.config, skip_tuning=args.skip_tuning)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    try:
        from .viz.viewer import run_view
    except ImportError as exc:
        print(f"stewart-dyn view needs meshcat: pip install 'stewart-dyn[viz]' ({exc})", file=sys.stderr)
        return 2
    return run_view(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stewart-dyn", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print the platform model summary")
    info.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    info.set_defaults(func=_cmd_info)
    rp = sub.add_parser("reproduce", help="identify -> tune -> evaluate -> report (the paper)")
    rp.add_argument("--out", default="results", help="output folder (default results/)")
    rp.add_argument("--config", default=None, help="TOML scenario (default: the packaged paper.toml)")
    rp.add_argument("--skip-tuning", action="store_true", help="do not run the GA")
    rp.set_defaults(func=_cmd_reproduce)
    vw = sub.add_parser("view", help="live meshcat viewer of the platform (optionally a motion); "
                        "serves on 127.0.0.1 unless --host is given")
    try:
        from .viz.viewer import add_view_arguments
        add_view_arguments(vw)
    except ImportError:  # meshcat not installed: the command explains itself when run
        pass
    vw.set_defaults(func=_cmd_view)
    sub.add_parser("tune", help="GA tuning of lambda_d (Eqs. 19-20); see stewart-dyn tune --help")
    sp = sub.add_parser("split", help="print the Eq. 25 nominal split as a Table 1-like table")
    sp.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    sp.add_argument("--gain", type=float, default=None,
                    help="P gain of the loop (V/m); default: the identification gain, 3.55")
    sp.set_defaults(func=_cmd_split)
    mj = sub.add_parser("export-mjcf", help="write the platform as MuJoCo MJCF")
    mj.add_argument("output", nargs="?", default="stewart_platform.xml", help="output file")
    mj.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    mj.add_argument("--timestep", type=float, default=1e-3, help="MuJoCo time step (s)")
    mj.set_defaults(func=_cmd_export_mjcf)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["tune"]:           # the tuning module owns its arguments
        from .tuning import main as tune_main
        return tune_main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except StewartDynError as exc:
        print(f"stewart-dyn {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
