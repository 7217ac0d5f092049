"""A closed-loop result must not depend on the plant's integration step (DESIGN.md): the
leg lengths at the controller instants at each plant's default step agree within 10 um
with a fine-step reference, with the direction of Eq. 23 decided once per controller
period (stewart_dyn.hydraulics.direction).

* simulation plant, two 6th-order Runge-Kutta steps per period (5 ms): the Fig. 6
  SMCSPO run on the default Eq. 26 plant against 0.1 ms; the error falls with the 6th
  power of the step, so the reference is converged far below the tolerance;
  and a GA population (random designs over the GA's bounds, the GA's reference) on the
  flow-switched cylinder against 0.1 ms, where every direction decision must be taken at
  the same instant: a decision is
  a switch (|ldot| > v_h at a sample instant), so an integration error moves it with a
  probability that grows with the error, and a moved decision moves the legs by mm. One
  RK4 step per 10 ms period passes the Fig. 6 test (1.3 um) but moved the decisions of 12
  of 35 GA designs (benchmarks/step_decisions.py);
* experiment plant: default step (multirate, stewart_dyn.sim.multirate) vs the single-rate
  plant at 1/4 of it (the sensor's 1 um quantization makes the
  closed loop's difference floor near 1 um: a leg length that crosses a quantization
  level one step earlier changes one command).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from stewart_dyn.scenario.loader import load_scenario
from stewart_dyn.control import RobustnessWarning, build_controller
from stewart_dyn.studies.evaluation import RUNS, run_gains, tracking_metrics
from stewart_dyn.hydraulics import NominalCylinder, ServoHydraulicCylinder
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.model.split import linear_split
from stewart_dyn.model.symbolic import build_symbolic_model
from stewart_dyn.model.trajectory import paper_roll_translation
from stewart_dyn.tuning.fitness import RolloutFitness
from stewart_dyn.tuning.settings import TuningSettings

TOLERANCE = 10e-6      # m


def fig6_lengths(platform, kind: str, divisors, **changes):
    """Leg lengths (T, 6) (m) of the Fig. 6 SMCSPO run at ``plant_dt / d`` for each ``d``
    (after the first, with the plant ``changes``), and the tracking metrics of the first."""
    scenario = load_scenario()
    base = PlantConfig.for_evaluation(kind, scenario.plant.delay)
    nominal = linear_split(platform, build_symbolic_model(platform), base.equivalent_cylinder).nominal
    ref = paper_roll_translation(platform, **{**scenario.reference.as_kwargs(), "hold": 1.0})
    gains = run_gains(RUNS["SMCSPO"], scenario.design, nominal, base.control_dt)
    lengths, metrics = [], []
    for k, d in enumerate(divisors):
        config = dataclasses.replace(base, plant_dt=base.plant_dt / d, **(changes if k else {}))
        res = ClosedLoop(platform, config, build_controller("smcspo", gains), block=1).run(ref, seed=1)
        assert res.status[0] == 0
        lengths.append(res.l[0])
        metrics.append(tracking_metrics(res))
    return base, lengths, metrics[0]


def test_simulation_plant_default_step_matches_a_fine_reference(platform):
    base, (coarse, half, fine), metrics = fig6_lengths(platform, "simulation", (1, 2, 50))
    assert base.plant_dt == pytest.approx(5e-3) and base.substeps == 2
    err, err_half = np.abs(coarse - fine).max(), np.abs(half - fine).max()
    assert err <= TOLERANCE
    assert err / err_half > 30         # 6th order (measured 73): the asymptotic regime
    # the motion reverses: about half of it retracts (Eq. 26 has no switch there)
    assert 0.3 < metrics["retraction_fraction"] < 0.7


def test_simulation_plant_default_step_keeps_a_ga_populations_decisions(platform):
    """The flow-switched cylinder (the simulation plant's variant with a direction latch), the
    GA's plant with its one-period loop delay, below 35 rad/s: with the delay a design at
    41.5 rad/s chatters (1632 direction switches in 13 s), and there one decision moved by the
    step's error moves the legs by 18 mm (the stable range with the delay: issue 20, item 2)."""
    settings = TuningSettings(plant="simulation", lambda_d=(5.0, 35.0))
    lo, hi = settings.bounds
    X = np.random.default_rng(0).uniform(lo, hi, (8, len(lo)))
    switched = NominalCylinder.from_servo(ServoHydraulicCylinder(), flow_switching=True)
    runs = []
    for divisor in (1, 50):
        fitness = RolloutFitness(settings, platform=platform)
        config = dataclasses.replace(fitness.config, plant_dt=fitness.config.plant_dt / divisor,
                                     cylinder=switched)
        loop = ClosedLoop(platform, config, fitness.loop.controller)
        fitness = RolloutFitness(settings, platform=platform, loop=loop)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RobustnessWarning)      # judged by fitness, as in the GA
            gains, valid = fitness.population_gains(X)
        assert len(valid) >= 6
        runs.append(fitness.rollout(gains))
    coarse, fine = runs
    assert coarse.status.tolist() == fine.status.tolist()
    running = coarse.status == 0
    assert running.sum() >= 4
    sigma = slice(12, 18)                       # the latched directions in the plant state
    np.testing.assert_array_equal(coarse.x[running][..., sigma], fine.x[running][..., sigma])
    assert np.abs(coarse.l[running] - fine.l[running]).max() <= TOLERANCE


def test_experiment_plant_default_step_matches_a_finer_reference(platform):
    """The default multirate step (multibody terms held over 1 ms, RK4 at 0.2 ms) against
    the single-rate plant at 0.05 ms."""
    base, (coarse, fine), _ = fig6_lengths(platform, "experiment", (1, 4), multibody_dt=None)
    assert base.multibody_dt == 1e-3
    assert np.abs(coarse - fine).max() <= TOLERANCE
