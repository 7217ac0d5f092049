"""Where the loop delay sits: SMC and SMCSPO on the Fig. 6 motion under each placement.

    python benchmarks/delay_placement.py [--plant experiment] [--lambda-d 20]
                                         [--identification PATH] [--duration 10]

The evaluation protocol's runs (:func:`stewart_dyn.studies.evaluation.evaluate_plant`: the scenario's
design, 3 s hold, noise seed 1) of the SMC (raw velocity) and SMCSPO with the
plant's one-period delay as ``none``, ``command`` (the default) and ``reading`` (a stale
sensor: the reference paired with the reading and SMCSPO's one-step predictor; also paired
without the predictor, and neither, the loops that drive the stale reading to the current
reference). The nominal model is the identified table ``--identification`` (default: the
packaged pipeline's output for the plant in ``identification/results/<plant>/``) or, if it
is missing, the analytic Eq. 25 split. Prints RMS / peak error (mm), input total variation
(V) and the lead coefficient of each run.

Measured on this machine (identified nominal models, compensated design, eps_s = 0.27 m/s),
RMS error in mm (input total variation in V):

=====================================  ============  ============  ============
run                                    exp. l_d 20   exp. l_d 28   sim. l_d 20
=====================================  ============  ============  ============
SMC, none                              0.120 (106)   0.065 (189)   9.47 (0.7)
SMC, command                           0.136 (106)   0.065 (192)   9.44 (2.0)
SMC, reading paired                    0.136 (106)   0.065 (192)   9.44 (2.0)
SMC, reading unpaired                  0.510 (106)   0.572 (192)   9.47 (2.0)
SMCSPO, none                           0.082 (31)    0.043 (34)    1.52 (1.2)
SMCSPO, command                        0.118 (31)    0.063 (34)    2.00 (1.5)
SMCSPO, reading paired + predictor     0.082 (36)    0.043 (63)    1.29 (1.2)
SMCSPO, reading paired, no predictor   0.118 (31)    0.063 (34)    2.00 (1.5)
SMCSPO, reading unpaired               0.662 (31)    0.649 (34)    2.15 (1.5)
=====================================  ============  ============  ============

The command placement and the paired stale reading give the same runs (the same
reading/reference pairs, the same plant input but for the first period); the unpaired
stale reading leads the motion by a period (lead coefficient 1.03-1.04 on SMCSPO, 0.81-0.91
on SMC); the predictor recovers the no-delay error on the experiment plant at the price of
input activity at higher lambda_d (63 V against 34 V at 28 rad/s), and on the simulation
plant (Eq. 23's direction switches, the nominal model's error) it is below the no-delay run.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from stewart_dyn import Platform
from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.control import RobustnessWarning
from stewart_dyn.studies.evaluation import STALE_SENSOR, Run, evaluate_plant, lead_coefficient
from stewart_dyn.identification import load_identification
from stewart_dyn.sim.loop_delay import NO_DELAY, LoopDelay
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import paper_roll_translation

COMMAND = LoopDelay("command", 1)


def runs(lambda_d: float) -> dict[str, Run]:
    """The compared runs: each controller under each placement."""
    out: dict[str, Run] = {}
    for name, kw in (("SMC", dict(controller="smc")), ("SMCSPO", dict(controller="smcspo"))):
        out[f"{name} | none"] = Run(**kw, lambda_d=lambda_d, delay=NO_DELAY)
        out[f"{name} | command"] = Run(**kw, lambda_d=lambda_d, delay=COMMAND)
        out[f"{name} | reading, paired{' + predictor' if name == 'SMCSPO' else ''}"] = Run(
            **kw, lambda_d=lambda_d, delay=STALE_SENSOR)
        out[f"{name} | reading, unpaired"] = Run(**kw, lambda_d=lambda_d, delay=STALE_SENSOR,
                                                  pair_reference=False, predict=False)
    out["SMCSPO | reading, paired, no predictor"] = Run("smcspo", lambda_d=lambda_d, delay=STALE_SENSOR,
                                                        predict=False)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="experiment", choices=("simulation", "experiment"))
    ap.add_argument("--lambda-d", type=float, default=20.0)
    ap.add_argument("--identification", type=Path, default=None)
    ap.add_argument("--duration", type=float, default=None, help="s of motion (default: the scenario's)")
    args = ap.parse_args()
    scenario = load_scenario()
    plat = Platform.from_urdf()
    config = PlantConfig.for_evaluation(args.plant, valve=scenario.plant.valve)
    results = Path(__file__).resolve().parents[1] / "identification" / "results"
    path = args.identification or results / args.plant / "identification.toml"
    if path.exists():
        nominal, source = load_identification(path, allow_flagged=True).nominal, str(path)
    else:
        split = linear_split(plat, build_symbolic_model(plat), config.equivalent_cylinder)
        nominal, source = split.nominal, "Eq. 25 split"
    kwargs = scenario.reference.as_kwargs()
    if args.duration is not None:
        kwargs["duration"] = args.duration
    ref = paper_roll_translation(plat, **kwargs)
    print(f"{args.plant} plant, nominal model: {source}; lambda_d = {args.lambda_d:g} rad/s, design "
          f"'{scenario.design.mode}', eps_s = {scenario.design.eps_s:g} m/s")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RobustnessWarning)     # printed by the design anyway
        ev = evaluate_plant(plat, config, nominal, scenario.design, ref,
                            runs=runs(args.lambda_d), progress=None)
    print(f"{'run':45s} {'RMS mm':>8s} {'peak mm':>8s} {'TV V':>8s} {'lead':>6s}  status")
    for label, m in ev.metrics.items():
        lead = lead_coefficient(ev.results[label], 1, config.control_dt)
        print(f"{label:45s} {m['rms_error_mm']:8.3f} {m['peak_error_mm']:8.3f} "
              f"{m['input_total_variation_V']:8.1f} {lead:6.2f}  {ev.results[label].status_text()[0]}")


if __name__ == "__main__":
    main()
