"""The options of ``stewart-dyn view`` and of the ``animate`` script, and the bounds they check,
importable without meshcat or Pinocchio (the command line's help and argument errors).

The viewer (:mod:`.viewer`), the scene (:mod:`.scene`), the recorder (:mod:`.recording`) and the
server (:mod:`.server`) take their bounds and defaults from here.
"""

from __future__ import annotations

import argparse

from ..core.validate import int_range, nonnegative_float, positive_float

#: Default animation frame rate (1/s).
DEFAULT_FPS = 30.0
#: Highest animation frame rate (1/s), and most plays of an animation.
MAX_FPS = 1000.0
MAX_REPETITIONS = 10_000
#: Host of the viewer's web server unless the user asks for another.
DEFAULT_HOST = "127.0.0.1"
#: The ``--fps`` option of ``view`` and ``animate``.
FPS = positive_float("--fps", "1/s", high=MAX_FPS)


def add_view_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``stewart-dyn view`` options to ``parser`` (for a sub-command parser)."""
    parser.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--poses", default=None, metavar="FILE",
                     help="poses to play: .npz (t and q / poses / x) or .csv (t,x,y,z,alpha,beta,gamma) "
                          "(default: none, the platform at home)")
    src.add_argument("--demo", action="store_true",
                     help="play the Fig. 6 reference (roll + translation) (default: off)")
    parser.add_argument("--fps", type=FPS, default=DEFAULT_FPS,
                        help=f"animation frame rate (1/s), in (0, {MAX_FPS:g}] (default: {DEFAULT_FPS:g})")
    parser.add_argument("--repetitions", type=int_range("--repetitions", 1, MAX_REPETITIONS), default=1,
                        help="times the animation plays (default: 1)")
    parser.add_argument("--open", action="store_true", help="open the viewer in the web browser (default: off)")
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address the viewer listens on (default: {DEFAULT_HOST}, this machine "
                             "only; 0.0.0.0 makes it reachable from the network)")
    parser.add_argument("--seconds", type=nonnegative_float("--seconds", "s"), default=None,
                        help="keep the viewer up this long (s) (default: until Ctrl+C or SIGTERM)")
    return parser


def add_animate_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of :func:`main_animate` to ``parser``."""
    parser.add_argument("--urdf", default=None, help="URDF file (default: the packaged model)")
    parser.add_argument("--poses", default=None, metavar="FILE",
                        help="poses to animate (.npz / .csv); default: the Fig. 6 reference")
    parser.add_argument("--out", default="results/animation.html", help="output HTML file")
    parser.add_argument("--fps", type=FPS, default=DEFAULT_FPS,
                        help=f"animation frame rate (1/s), in (0, {MAX_FPS:g}] (default {DEFAULT_FPS:g})")
    return parser
