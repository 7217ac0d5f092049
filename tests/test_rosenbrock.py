"""The linearly implicit step of the held experiment plant (stewart_dyn.sim.rosenbrock): the
structured solve is the dense one, ROS2 converges to the explicit held plant with its
second order from a moving state, and the configuration is validated."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.sim.multirate import held_multibody_terms
from stewart_dyn.sim.loop_delay import LoopDelay
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics, delayed_plant_step, plant_step
from stewart_dyn.studies.robustness import PlantSpread
from stewart_dyn.sim.rosenbrock import dense_reference_step, rosenbrock_dynamics
from stewart_dyn.model.symbolic import build_symbolic_model

from test_multirate import drawn_parameters, moving_state


@pytest.fixture(scope="module")
def sym(platform):
    return build_symbolic_model(platform)


@pytest.mark.parametrize("drawn", [False, True])
def test_structured_solve_is_the_dense_solve(platform, sym, drawn):
    """One ROS2 step by the per-leg elimination equals the same step with the assembled
    36 x 36 (drawn plant: 101 x 101) matrix solved densely, to 1e-7 of the step's change
    (plus the round-off of the state's magnitude; the dense solve of entries up to 1e10 is
    good to about 1e-9, a wrong elimination is off by 1e-3)."""
    config = replace(PlantConfig.experiment(), plant_dt=1e-3, hydraulic_step="ros2")
    if drawn:
        config = replace(config, spread=PlantSpread.from_toml())
    step, dense = rosenbrock_dynamics(config, 1e-3), dense_reference_step(config, 1e-3)
    slow = held_multibody_terms(sym, platform, config, 1e-3)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = moving_state(platform, rng)
        if drawn:
            x = np.concatenate([x, drawn_parameters(platform, config)])
        uw = np.concatenate([rng.normal(0.0, 2.0, 6), np.array(slow(x)).ravel()])
        got, want = np.array(step(x, uw)[0]).ravel(), np.array(dense(x, uw)).ravel()
        change = np.abs(want - x)
        for part in (slice(0, 6), slice(6, 12), slice(12, 36)):
            assert np.abs(got - want)[part].max() <= 1e-7 * change[part].max() + 1e-12 * np.abs(x[part]).max(), part
        assert change[6:12].max() > 0.05                 # a real step (m/s), not a rest state


def test_ros2_converges_with_second_order(platform, sym):
    """One held 1 ms step from moving states: ROS2 against the explicit held plant at
    1/64 ms (RK4) falls by more than 8x from 0.1 to 0.025 ms (second order: 16x; measured
    15x and 18x), and the explicit plant's own step is converged at 1/64 ms."""
    base = replace(PlantConfig.experiment(), plant_dt=1 / 64000)
    f = continuous_dynamics(sym, platform, base)
    reference = plant_step(sym, platform, base, f, 1)
    rng = np.random.default_rng(7)
    for _ in range(2):
        x, u = moving_state(platform, rng), rng.normal(0.0, 2.0, 6)
        exact = np.array(reference(x, u)[0]).ravel()
        errors = []
        for dt in (1e-4, 2.5e-5):
            step = plant_step(sym, platform, replace(base, plant_dt=dt, hydraulic_step="ros2"), f, 1)
            errors.append(np.abs(np.array(step(x, u)[0]).ravel() - exact)[:6].max())
        assert errors[0] / errors[1] > 8.0, errors
        assert errors[1] < 1e-7                          # m or rad after 1 ms


def test_hydraulic_step_is_validated():
    assert PlantConfig.experiment().hydraulic_step == "rk4"
    with pytest.raises(ConfigurationError, match="hydraulic_step"):
        PlantConfig.experiment(multibody_dt=None, hydraulic_step="ros2")
    with pytest.raises(ConfigurationError, match="hydraulic_step"):
        PlantConfig.experiment(hydraulic_step="euler")


def test_ros2_period_converges_to_the_explicit_plant(platform, sym):
    """A whole controller period (10 ms: ten refreshes of the held multibody terms, the
    previous command over the computation delay's first half, then the new one) from moving
    states: ROS2 against the explicit held plant at 1/64 ms falls by more than 3x per halving
    of the step from 0.1 to 0.025 ms (second order: 4x; measured 3.5x-4.0x) and is within
    2e-6 m at 0.025 ms (measured 0.4 and 0.9 um from these violent transients). A
    right-hand side, command segment or held-term refresh that differed from the explicit
    plant's leaves a deviation that does not fall with the step (the rod forces 0.1 % larger
    in the ROS2 step only: 3.2x, then 2.3x)."""
    base = replace(PlantConfig.experiment(), plant_dt=1 / 64000, delay=LoopDelay(computation=0.5))
    f = continuous_dynamics(sym, platform, base)
    reference = delayed_plant_step(sym, platform, base, f)
    rng = np.random.default_rng(11)
    for _ in range(2):
        x, u_early, u_late = moving_state(platform, rng), rng.normal(0.0, 1.0, 6), rng.normal(0.0, 1.0, 6)
        exact = np.array(reference(x, u_early, u_late)[0]).ravel()
        errors = []
        for dt in (1e-4, 5e-5, 2.5e-5):
            step = delayed_plant_step(sym, platform, replace(base, plant_dt=dt, hydraulic_step="ros2"), f)
            errors.append(np.abs(np.array(step(x, u_early, u_late)[0]).ravel() - exact)[:6].max())
        assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0, errors
        assert errors[2] < 2e-6, errors                   # m or rad after 10 ms
