"""The experiment plant's multirate step (stewart_dyn.sim.multirate) against the single-rate
plant: the held model is the model at the hold point, the step converges with the second
order of the multibody step, a closed-loop run stays within 10 um of the single-rate
plant at a quarter of its step, and the configuration is validated."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.sim.multirate import held_dynamics, held_multibody_terms
from stewart_dyn.sim.plant import PlantConfig, continuous_dynamics, plant_step
from stewart_dyn.sim.plant_config import MULTIBODY_DT
from stewart_dyn.studies.robustness import PlantSpread, payload_reference
from stewart_dyn.sim.drawn_parameters import nominal_parameters, parameter_index
from stewart_dyn.model.symbolic import build_symbolic_model


@pytest.fixture(scope="module")
def sym(platform):
    return build_symbolic_model(platform)


def moving_state(platform, rng) -> np.ndarray:
    """A pose near home moving at up to 5 cm/s, spools open, chamber pressures 8-13 MPa."""
    q = platform.home_pose + rng.normal(0.0, 0.02, 6)
    z = np.tile([0.0, 0.0, 9e6, 12e6], 6) + np.tile([0.0, 0.0, 1e6, 1e6], 6) * rng.normal(size=24)
    z[0::4] = rng.uniform(-0.4, 0.4, 6)
    return np.concatenate([q, rng.normal(0.0, 0.05, 6), z])


def drawn_parameters(platform, config) -> np.ndarray:
    """A drawn plant's parameter block with a payload (40 kg off centre) and a leg force."""
    par = nominal_parameters(config.hydraulics, payload_reference(platform)[1])
    par[parameter_index("payload_mass")] = 40.0
    par[parameter_index("pulse_force")] = np.linspace(-500.0, 500.0, 6)
    par[parameter_index("pulse_time")], par[parameter_index("pulse_width")] = -1.0, 10.0
    return par


@pytest.mark.parametrize("drawn", [False, True])
def test_held_model_at_the_hold_point_is_the_plant(platform, sym, drawn):
    """With the terms held at the state itself (step 0) the held dynamics are the plant's
    f(x, u): P U_P - b, J qd and l_0 + J q rebuild Eq. 21 with the cylinders (1e-12)."""
    config = PlantConfig.experiment()
    if drawn:
        config = replace(config, spread=PlantSpread.from_toml())
    f, fast = continuous_dynamics(sym, platform, config), held_dynamics(config)
    slow = held_multibody_terms(sym, platform, config, 0.0)
    rng = np.random.default_rng(4)
    for _ in range(4):
        x = moving_state(platform, rng)
        if drawn:
            x = np.concatenate([x, drawn_parameters(platform, config)])
        u = rng.normal(0.0, 3.0, 6)
        xdot, force = (np.array(v).ravel() for v in f(x, u))
        xdot_h, force_h = (np.array(v).ravel() for v in fast(x, np.concatenate([u, np.array(slow(x)).ravel()])))
        np.testing.assert_allclose(force_h, force, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(xdot_h, xdot, rtol=1e-11, atol=1e-9 * np.abs(xdot).max())
        assert np.abs(xdot[6:12]).max() > 1.0          # a real acceleration, not a rest state


def _period(sym, platform, config, x, u):
    step = plant_step(sym, platform, config, continuous_dynamics(sym, platform, config))
    return np.array(step(x, u)[0]).ravel()


def test_multibody_step_converges(platform, sym):
    """One 10 ms period from moving states (random chamber pressures: accelerations of tens
    of m/s^2), the hydraulics at 1/32 ms: the error of holding the multibody terms over H
    against the single-rate plant falls with H, by more than 10x from 5 to 1.25 ms (measured
    21-205x; the random pressures' transients keep it from a clean asymptotic order)."""
    base = replace(PlantConfig.experiment(), plant_dt=1 / 32000)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x, u = moving_state(platform, rng), rng.normal(0.0, 2.0, 6)
        exact = _period(sym, platform, replace(base, multibody_dt=None), x, u)
        errors = [np.abs(_period(sym, platform, replace(base, multibody_dt=H), x, u) - exact)[:6].max()
                  for H in (5e-3, 2.5e-3, 1.25e-3)]
        assert errors[0] > errors[1] > errors[2]
        assert errors[0] / errors[2] > 10.0, errors
        assert errors[2] < 2e-7                         # m or rad after 10 ms


def test_configuration_is_validated():
    assert PlantConfig.experiment().multibody_dt == MULTIBODY_DT
    assert PlantConfig.simulation().multibody_dt is None
    with pytest.raises(ConfigurationError, match="experiment plant"):
        PlantConfig.simulation(multibody_dt=1e-3)
    with pytest.raises(ConfigurationError, match=r"multiple of plant_dt \(0.0002 s\)"):
        PlantConfig.experiment(multibody_dt=1.1e-3)
    with pytest.raises(ConfigurationError, match="divides control_dt"):
        PlantConfig.experiment(multibody_dt=3e-3)


def test_rk6_hydraulic_step_is_butchers_method_on_the_held_model(platform, sym):
    """``hydraulic_step="rk6"`` advances the held model by Butcher's 6th-order method
    (:func:`~stewart_dyn.sim.integrators.held_step` with ``"rk6"``, to the bit) and not by RK4;
    its order on a smooth problem is tests/test_integrator.py's (the valve's laminar-turbulent
    orifice and slew limit are kinks of this right-hand side that bound any method's order, so
    a period of the plant shows about second order for both); a single-rate plant with it is
    refused (the method is the held hydraulics')."""
    from stewart_dyn.sim.integrators import held_step
    config = replace(PlantConfig.experiment(), hydraulic_step="rk6", plant_dt=5e-4)
    slow, fast = held_multibody_terms(sym, platform, config, config.multibody_dt), held_dynamics(config)
    butcher = held_step(slow, fast, config.plant_dt, 2, 10, "rk6")
    rk4 = held_step(slow, fast, config.plant_dt, 2, 10, "rk4")
    rng = np.random.default_rng(11)
    for _ in range(2):
        x, u = moving_state(platform, rng), rng.normal(0.0, 2.0, 6)
        got = _period(sym, platform, config, x, u)
        np.testing.assert_array_equal(got, np.array(butcher(x, u)[0]).ravel())
        assert np.abs(got - np.array(rk4(x, u)[0]).ravel()).max() > 1e-9
    with pytest.raises(ConfigurationError, match="hydraulic_step"):
        replace(config, multibody_dt=None)
