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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stewart-dyn", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="print the platform model summary")
    info.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    info.set_defaults(func=_cmd_info)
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
