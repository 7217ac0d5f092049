"""Identify M_TL and C_TL of all 6 cylinders x 2 directions (the paper's Table 1).

    python identification/identify_platform.py --system table1            # built-in test system
    python identification/identify_platform.py --system table1 --loop sampled --noise-mm 0.05
    python identification/identify_platform.py --system simulation   # the project's plants
    python identification/identify_platform.py --system experiment   # proportional-valve rig
    python identification/identify_platform.py --system experiment --valve servo
    python identification/identify_platform.py --system experiment --config my_platform.toml --out results/mine

Writes ``identification.toml``, ``table1.csv``, ``table1.md`` (and ``comparison.md`` when
the system knows its true parameters) and ``figures/`` under ``--out`` (default
``results/identification/<system>`` in the working directory, ``experiment_servo`` for the
servo-valve rig; ``--out identification/results/<system>`` refreshes the committed results), printing
progress as it goes.

A system is a function ``(args) -> SystemSetup`` registered in :data:`SYSTEMS`; it supplies
the respond factory ``factory(j, direction) -> respond``, the identification loop's gain
``kp`` (V/m), the spool constants ``k_sv`` (6, 2) (N/V) and, optionally, reference values to
compare with. The project's plants (``simulation``, ``experiment``) are two such functions.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import matplotlib
import numpy as np

from stewart_dyn.identification import (ExperimentDesign, FitOptions, RespondFactory,
                                        run_platform_identification)
from stewart_dyn.identification.testsystems import (TABLE1, TABLE1_K_SV, TABLE1_KP,
                                                    table1_factory, table1_parameters)
from stewart_dyn.core.validate import int_range, nonnegative_float, positive_float
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.model.nominal import DIRECTIONS, N_LEGS

#: Without ``--out``: ``results/identification/<system>`` of the working directory (git-ignored in
#: the repository); the committed results are refreshed with ``--out identification/results/<system>``.
DEFAULT_ROOT = Path("results") / "identification"


def default_folder(args: argparse.Namespace) -> str:
    """The results folder of a system: its name, ``experiment_servo`` for the second rig (so
    that the two rigs' results never overwrite each other)."""
    servo = args.system == "experiment" and getattr(args, "valve", "proportional") == "servo"
    return "experiment_servo" if servo else args.system


@dataclass(frozen=True)
class SystemSetup:
    """What a system contributes to the identification campaign.

    Attributes
    ----------
    factory : RespondFactory
        ``factory(j, direction) -> respond(u) -> y`` for 0-based leg ``j``.
    kp : float
        Proportional gain of the position loop that ``respond`` closes (V/m).
    k_sv : ndarray, shape (6, 2)
        Spool constants (N/V), columns [expansion, retraction].
    reference : dict or None
        ``{(leg 1..6, direction): (omega_n, zeta, M_TL, C_TL)}`` to compare with.
    loop : str
        ``"continuous"`` (analog P loop) or ``"sampled"`` (digital P at fs).
    delay : int
        Sensor delay (samples) inside the loop.
    notes : str
        Stored in ``[conditions].notes``.
    """

    factory: RespondFactory
    kp: float
    k_sv: np.ndarray
    reference: dict | None
    loop: str = "continuous"
    delay: int = 0
    notes: str = ""


def table1_system(args: argparse.Namespace) -> SystemSetup:
    """Asymmetric P-controlled cylinders with Table 1's expansion and retraction rows."""
    factory = table1_factory(parametrization=args.parametrization, fs=args.fs,
                             noise_rms=1e-3 * args.noise_mm, loop=args.loop, delay=args.delay,
                             seed=args.seed)
    k_sv = np.tile([TABLE1_K_SV[d] for d in DIRECTIONS], (N_LEGS, 1))
    reference = {}
    for leg, d in TABLE1:
        p = table1_parameters(leg, d, args.parametrization)
        reference[(leg, d)] = (p.omega_n, p.zeta, p.mass, p.damping)
    notes = (f"built-in Table 1 test system ({args.parametrization} parametrization), "
             f"{args.loop} P loop, {args.noise_mm:g} mm RMS position noise, seed {args.seed}")
    return SystemSetup(factory, TABLE1_KP, k_sv, reference, args.loop, args.delay, notes)


def plant_system(args: argparse.Namespace) -> SystemSetup:
    """The project's simulated platform: ``simulation`` (Eq. 23 cylinders, ideal sensors)
    or ``experiment`` (valve-driven hydraulics, 20 um noise, 1 um resolution, one-sample
    delay; ``--valve`` proportional, the default rig, or servo)."""
    from stewart_dyn import Platform
    from stewart_dyn.identification.on_plant import plant_respond_factory, spool_constants
    from stewart_dyn.sim.plant import PlantConfig
    from stewart_dyn.model.split import linear_split
    from stewart_dyn.model.symbolic import build_symbolic_model

    scenario = load_scenario(args.config)
    plat = Platform.from_urdf(scenario.plant.urdf_path)
    idn = scenario.identification
    kind = "simulation" if args.system == "simulation" else "experiment"
    kp0, hold0, delay = idn.loop(kind)
    kp = kp0 if args.kp is None else args.kp
    hold = hold0 if args.hold_gain is None else args.hold_gain
    damping = idn.loop_damping(kind) if args.hold_damping is None else args.hold_damping
    # the plant as stewart-dyn reproduce identifies it; valve-driven: the loop gain in N/m with
    # the Eq. 23 cylinder whose no-load velocity is the valve's (PlantConfig.equivalent_cylinder)
    config = PlantConfig.for_evaluation(kind, scenario.plant.identification_delay(delay), valve=args.valve)
    cylinder = config.equivalent_cylinder
    factory = plant_respond_factory(plat, config, kp, ramp_speed=1e-3 * args.ramp_mm_s,
                                    hold_gain=hold, hold_damping=damping, seed=args.seed,
                                    start_offset=0.5e-3 * args.ramp_mm_s * _design(args).duration_s)
    k_sv = spool_constants(config)          # Table 1's convention, as stewart-dyn reproduce uses
    split = linear_split(plat, build_symbolic_model(plat), cylinder)
    reference = split.reference(kp)
    rig = f" ({args.valve} valve)" if args.system == "experiment" else ""
    notes = (f"{args.system} plant{rig}; digital P loop {kp:g} V/m on the leg under test, "
             f"{hold:g} V/m + {damping:g} V s/m on the holding legs; reference: the "
             "analytic Eq. 25 split at home")
    return SystemSetup(factory, kp, k_sv, reference, "sampled", config.delay.loop_samples, notes)


#: Systems selectable with ``--system``; the project's plants register here.
SYSTEMS: dict[str, Callable[[argparse.Namespace], SystemSetup]] = {
    "table1": table1_system, "simulation": plant_system, "experiment": plant_system}


def _design(args: argparse.Namespace) -> ExperimentDesign:
    return ExperimentDesign(fs=args.fs, n_period=args.n_period, amplitude=1e-3 * args.amplitude_mm,
                            n_periods=args.periods, n_settle=args.settle, f_max_hz=args.f_max_hz)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--system", choices=sorted(SYSTEMS), default="table1")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"output directory (default: {DEFAULT_ROOT}/<system> in the working directory, "
                             f"{DEFAULT_ROOT}/experiment_servo for --valve servo)")
    parser.add_argument("--parametrization", choices=("physical", "modal"), default="physical",
                        help="table1: build the cylinders from the printed (M_TL, C_TL) or "
                             "(omega_n, zeta)")
    parser.add_argument("--loop", choices=("continuous", "sampled"), default="continuous",
                        help="table1: analog P loop or digital P controller at fs")
    parser.add_argument("--delay", type=int_range("--delay", 0, 1), default=0, help="sensor delay (samples)")
    parser.add_argument("--noise-mm", type=nonnegative_float("--noise-mm", "mm", high=10.0),
                        default=0.02, help="position noise, mm RMS")
    parser.add_argument("--seed", type=int_range("--seed", 0), default=0)
    parser.add_argument("--fs", type=positive_float("--fs", "Hz", high=1e5), default=100.0, help="sample rate (Hz)")
    parser.add_argument("--n-period", type=int_range("--n-period", 16, 2**20), default=256, help="TSP period (samples)")
    parser.add_argument("--periods", type=int_range("--periods", 2, 1000), default=6, help="averaged periods")
    parser.add_argument("--settle", type=int_range("--settle", 1, 1000), default=1, help="settling periods")
    parser.add_argument("--amplitude-mm", type=positive_float("--amplitude-mm", "mm", high=50.0),
                        default=1.0, help="TSP peak (mm)")
    parser.add_argument("--f-max-hz", type=positive_float("--f-max-hz", "Hz", high=5e4), default=10.0, help="TSP band edge (Hz)")
    parser.add_argument("--ramp-mm-s", type=positive_float("--ramp-mm-s", "mm/s", high=100.0),
                        default=15.0, help="ramp speed (mm/s)")
    parser.add_argument("--method", choices=("frequency", "impulse"), default="frequency")
    parser.add_argument("--valve", choices=("proportional", "servo"), default="proportional",
                        help="experiment: the rig's valve (proportional: the default rig)")
    loops = load_scenario().identification
    parser.add_argument("--kp", type=positive_float("--kp", "V/m", high=1e4), default=None,
                        help=f"plants: P gain of the leg under test (V/m); default the packaged scenario's "
                             f"[identification]: {loops.kp:g} (simulation) or {loops.experiment_kp:g} (experiment)")
    parser.add_argument("--hold-gain", type=positive_float("--hold-gain", "V/m", high=1e4), default=None,
                        help=f"plants: P gain of the holding legs (V/m); default {loops.hold_gain:g} (simulation) "
                             f"or {loops.experiment_hold_gain:g} (experiment)")
    parser.add_argument("--hold-damping", type=nonnegative_float("--hold-damping", "V s/m", high=1e3), default=None,
                        help=f"plants: D gain of the holding legs (V s/m); default {loops.hold_damping:g} "
                             f"(simulation) or {loops.experiment_hold_damping:g} (experiment)")
    parser.add_argument("--config", default=None, metavar="FILE",
                        help="plants: scenario TOML (your platform's [plant] urdf, [identification] loops, "
                             "[plant] delay and valve) (default: the packaged paper.toml)")
    parser.add_argument("--no-plots", action="store_true")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    matplotlib.use("Agg")  # a script: figures go to files
    args = parse_args(argv)
    setup = SYSTEMS[args.system](args)
    design = ExperimentDesign(fs=args.fs, n_period=args.n_period,
                              amplitude=1e-3 * args.amplitude_mm, n_periods=args.periods,
                              n_settle=args.settle, f_max_hz=args.f_max_hz)
    options = FitOptions(method=args.method, loop=setup.loop, delay=setup.delay)
    print(f"identifying '{args.system}': {N_LEGS} cylinders x {len(DIRECTIONS)} directions, "
          f"{design.duration_s:.1f} s per experiment, ramp {args.ramp_mm_s:g} mm/s")
    out = args.out if args.out is not None else DEFAULT_ROOT / default_folder(args)
    pid = run_platform_identification(setup.factory, setup.kp, setup.k_sv, out,
                                      reference=setup.reference, plots=not args.no_plots,
                                      design=design, ramp_speed=1e-3 * args.ramp_mm_s,
                                      options=options, system=args.system, notes=setup.notes)
    flagged = [f"leg{j + 1}.{d}" for (j, d), r in pid.results.items() if not r.ok]
    print(f"done in {pid.elapsed_s:.1f} s; " +
          (f"FLAGGED: {', '.join(flagged)}" if flagged else "all 12 fits ok"))
    return 1 if flagged else 0


def cli(argv: list[str] | None = None) -> int:
    """:func:`main` for the command line (:func:`stewart_dyn.cli.run_script`)."""
    from stewart_dyn.cli import run_script
    return run_script(main, "identify_platform.py", argv)


if __name__ == "__main__":
    sys.exit(cli())
