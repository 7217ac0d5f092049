"""The runners of ``stewart-dyn reproduce`` and ``stewart-dyn robustness`` (their options are in
:mod:`stewart_dyn.cli`); imported only when one of them runs, not for ``--help``."""

from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from dataclasses import replace
from pathlib import Path

import tomli_w

from ..control.warning_summary import print_summary
from ..core.atomic import writable_folder
from ..core.outlock import output_lock
from ..core.progress import log_to_stdout
from ..identification import load_identification
from ..model.platform import Platform
from ..model.split import linear_split
from ..model.symbolic import build_symbolic_model
from ..scenario.loader import load_scenario
from ..scenario.schema import check_section
from ..sim.plant_config import PlantConfig
from . import design_warnings, reproduce
from .report import write_report
from .robustness.stage import report_section, robustness_stage


def _scenario_with_seed(config: str | None, seed: int, folder: Path) -> Path:
    """A scenario file: ``config`` (or the packaged one) with ``[tuning] seed = seed``."""
    scenario = load_scenario(config)             # validates ``config`` before anything runs
    path = folder / "scenario.toml"
    path.write_text(tomli_w.dumps(scenario.with_changes("tuning", seed=seed).to_tables()), encoding="utf-8")
    return path


def run_reproduce(args: argparse.Namespace) -> int:
    """``stewart-dyn reproduce``: identify -> tune -> evaluate -> report into ``args.out``."""
    with tempfile.TemporaryDirectory(prefix="stewart-dyn-") as tmp, log_to_stdout(args.quiet):
        config = args.config if args.seed is None else _scenario_with_seed(args.config, args.seed,
                                                                            Path(tmp))
        report = reproduce.run(args.out, config, skip_tuning=args.skip_tuning, all_figures=args.all_figures)
    if args.quiet:
        print(f"wrote {report}")
    return 0


def run_robustness(args: argparse.Namespace) -> int:
    """``stewart-dyn robustness``: the Monte-Carlo study over drawn experiment plants into ``args.out``."""
    scenario = load_scenario(args.config)
    changes = {k: v for k, v in (("plants", args.plants), ("seed", args.seed), ("spread", args.spread),
                                 ("failure_rms_mm", args.failure_rms), ("failure_peak_mm", args.failure_peak),
                                 ("precision", args.precision))
               if v is not None}
    if args.no_tuning:
        changes["tuning"] = False
    settings = check_section("robustness", replace(scenario.robustness, **changes), "command line")
    plat = Platform.from_urdf(scenario.plant.urdf_path)
    if args.identification:
        nominal = load_identification(args.identification, allow_flagged=True).nominal
    else:
        config = PlantConfig.for_evaluation("experiment", scenario.plant.delay,
                                            valve=scenario.plant.valve)
        nominal = linear_split(plat, build_symbolic_model(plat), config.equivalent_cylinder).nominal
    writable_folder(args.out)                    # before any work; a bad argument above writes nothing
    violations: Counter = Counter()
    listed: str | None = None                  # the report, once written
    try:
        with output_lock(args.out, "stewart-dyn robustness"), log_to_stdout(args.quiet):
            with design_warnings.collected() as violations:       # one line, and a note in the report
                result = robustness_stage(plat, nominal, scenario, args.out, settings=settings,
                                          lambda_ga=args.lambda_ga, resume=args.resume, scheduler=args.scheduler)
            html = write_report(Path(args.out) / "robustness.html", "stewart-dyn: robustness over drawn plants",
                                [report_section(result), *filter(None, [design_warnings.note_section(violations)])])
            listed = str(html)
    finally:
        print_summary(violations, "stewart-dyn robustness", listed_in=listed)
    best = {r["controller"]: r for r in result.study.summary() if r["scenario"] == "fig6"}
    print("; ".join(f"{k}: RMS median {r['rms_mm_median']:.3f} mm, failed {100 * r['failure_rate']:.1f} %"
                    for k, r in best.items()))
    print(f"wrote {html} ({result.study.plants.n} plants, rollouts {result.study.seconds:.0f} s over "
          f"{result.study.timed_units} timed units)")
    return 0
