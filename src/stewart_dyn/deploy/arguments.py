"""The options of ``stewart-dyn export-controller`` and ``stewart-dyn rig`` and their defaults,
importable without CasADi or Pinocchio (the command line's help and argument errors); the commands
run in :mod:`.command`, the safety limits and modes are used by :mod:`.export` and :mod:`.rig`.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
from pathlib import Path

from ..core.lazy import Deferred

#: Command rate limit (V/s) of the exported loop (:mod:`.export`).
RATE_LIMIT = 250.0
#: No command towards a stroke end read closer than this (m).
STROKE_GUARD = 0.02
#: Periods without a valid reading before the watchdog trips, and of the ramp to zero.
WATCHDOG_PERIODS = 10
RAMP_PERIODS = 20
#: The rig's timing modes (:class:`~.rig.Rig`).
MODES = ("lockstep", "wallclock")
#: Where ``reproduce`` leaves the experiment plant's identification and the GA result.
DEFAULT_IDENTIFICATION = Path("results") / "identification_experiment.toml"
DEFAULT_TUNING = Path("results") / "tuning.toml"
DEFAULT_LISTEN = "127.0.0.1:47000"


def address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (an IPv4 address, a port in [0, 65535]; 0: ephemeral) -> ``(host, port)``."""
    host, sep, port = text.rpartition(":")
    try:
        ipaddress.IPv4Address(host)
        value = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid address {text!r}: must be IPV4:PORT, e.g. {DEFAULT_LISTEN}") from None
    if not sep or not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"invalid address {text!r}: the port must be in [0, 65535]")
    return host, value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid duration {text!r}: a number of seconds > 0") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"invalid duration {value!r}: must be a finite number of seconds > 0")
    return value


def _add_design_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default=None, metavar="FILE", help="scenario TOML (default: the packaged paper.toml)")
    p.add_argument("--identification", default=None, metavar="FILE",
                   help=f"identification.toml of the experiment rig (default: {DEFAULT_IDENTIFICATION} if present, "
                        "else the Eq. 25 split of its cylinders)")
    p.add_argument("--tuning", default=None, metavar="FILE",
                   help=f"tuning.toml whose lambda_d and design mode are used (default: {DEFAULT_TUNING} if present, "
                        "else the scenario's [design])")
    p.add_argument("--motion", type=_seconds, default=None, metavar="S",
                   help="duration of the Fig. 6 motion (default: the scenario's [reference] duration)")


def add_commands(sub) -> None:
    """Register ``export-controller`` and ``rig`` on the sub-parsers ``sub``."""
    ex = sub.add_parser("export-controller", help="write the designed SMCSPO as a standalone real-time C99 "
                        "program (UDP, see its README.md)")
    ex.add_argument("--out", required=True, metavar="DIR", help="folder of the C project (created)")
    _add_design_arguments(ex)
    ex.add_argument("--rate-limit", type=float, default=RATE_LIMIT, metavar="V_S",
                    help=f"command rate limit, V/s (default: {RATE_LIMIT:g})")
    ex.add_argument("--stroke-guard", type=float, default=STROKE_GUARD, metavar="M",
                    help=f"no command towards a stroke end closer than this, m (default: {STROKE_GUARD:g})")
    ex.add_argument("--watchdog", type=int, default=WATCHDOG_PERIODS, metavar="PERIODS",
                    help=f"periods without a valid reading before the watchdog trips (default: {WATCHDOG_PERIODS})")
    ex.add_argument("--ramp", type=int, default=RAMP_PERIODS, metavar="PERIODS",
                    help=f"periods of the ramp to zero (default: {RAMP_PERIODS})")
    ex.add_argument("--build", action="store_true", help="also run make there (default: only write)")
    ex.set_defaults(func=Deferred("stewart_dyn.deploy.command", "run_export"))
    rg = sub.add_parser("rig", help="serve the simulated experiment rig over UDP for the exported controller")
    rg.add_argument("--listen", type=address, default=address(DEFAULT_LISTEN), metavar="HOST:PORT",
                    help=f"address to listen on (default: {DEFAULT_LISTEN}; port 0: an ephemeral one, printed)")
    rg.add_argument("--duration", type=_seconds, default=None, metavar="S",
                    help="stop after S s of simulated time (default: when the controller says BYE)")
    rg.add_argument("--view", action="store_true", help="show the motion live in meshcat (needs the viz extra)")
    rg.add_argument("--mode", choices=MODES, default="lockstep",
                    help="lockstep: one period per command, the offline trajectory whatever the timing "
                         "(default); wallclock: the rig's own 100 Hz clock, a late command is held")
    rg.add_argument("--seed", type=int, default=1, metavar="N", help="sensor-noise seed (default: 1, the evaluation's)")
    rg.add_argument("--timeout", type=_seconds, default=2.0, metavar="S",
                    help="end the session after S s without a command (default: 2)")
    rg.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO (default: ask, say when refused)")
    rg.add_argument("--record", default=None, metavar="FILE", help="save readings, leg lengths, commands, timing (.npz)")
    _add_design_arguments(rg)
    rg.set_defaults(func=Deferred("stewart_dyn.deploy.command", "run_rig"))
