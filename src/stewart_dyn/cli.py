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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stewart-dyn", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print the platform model summary")
    info.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    info.set_defaults(func=_cmd_info)
    mj = sub.add_parser("export-mjcf", help="write the platform as MuJoCo MJCF")
    mj.add_argument("output", nargs="?", default="stewart_platform.xml", help="output file")
    mj.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    mj.add_argument("--timestep", type=float, default=1e-3, help="MuJoCo time step (s)")
    mj.set_defaults(func=_cmd_export_mjcf)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except StewartDynError as exc:
        print(f"stewart-dyn {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
