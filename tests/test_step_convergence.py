"""A closed-loop result must not depend on the plant's integration step (DESIGN.md): the
leg lengths at the controller instants at plant_dt and plant_dt/4 agree within 10 um over
the Fig. 6 motion on both plants, with the direction of Eq. 23 decided once per controller
period (stewart_dyn.hydraulics.direction)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stewart_dyn.config import load_scenario
from stewart_dyn.evaluation import RUNS, run_gains, tracking_metrics
from stewart_dyn.control import build_controller
from stewart_dyn.hydraulics import NominalCylinder
from stewart_dyn.plant import PlantConfig
from stewart_dyn.simulate import ClosedLoop
from stewart_dyn.split import linear_split
from stewart_dyn.symbolic import build_symbolic_model
from stewart_dyn.trajectory import paper_roll_translation


@pytest.mark.parametrize("kind", ["simulation", "experiment"])
def test_leg_lengths_converge_with_the_plant_step(platform, kind):
    scenario = load_scenario()
    base = PlantConfig.for_evaluation(kind, scenario["plant"]["delay_samples"])
    cylinder = (base.cylinder if kind == "simulation"
                else NominalCylinder.from_servo(base.hydraulics, basis="velocity"))
    nominal = linear_split(platform, build_symbolic_model(platform), cylinder).nominal
    ref = paper_roll_translation(platform, **{**scenario["reference"], "hold": 1.0})
    gains = run_gains(RUNS["SMCSPO"], scenario["design"], nominal, base.control_dt)
    lengths, metrics = [], []
    for divisor in (1, 4):
        config = dataclasses.replace(base, plant_dt=base.plant_dt / divisor)
        res = ClosedLoop(platform, config, build_controller("smcspo", gains), block=1).run(ref, seed=1)
        assert res.status[0] == 0
        lengths.append(res.l[0])
        metrics.append(tracking_metrics(res))
    assert np.abs(lengths[0] - lengths[1]).max() <= 10e-6
    # the direction switches of Eq. 23 are exercised: about half the motion retracts
    assert 0.3 < metrics[0]["retraction_fraction"] < 0.7
