"""Signal-compression identification on the project's simulation plant (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.hydraulics import NominalCylinder
from stewart_dyn.identification import ExperimentDesign, FitOptions, identify_platform
from stewart_dyn.identification.on_plant import (coupled_loop_prediction, gravity_stiffness,
                                                 plant_respond_factory, spool_constants)
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.model.split import IDENTIFICATION_GAIN, linear_split
from stewart_dyn.model.symbolic import build_symbolic_model

HOLD_GAIN, HOLD_DAMPING, RAMP = 4320.0, 43.2, 0.015   # data/paper.toml [identification]


def identify_legs(platform, legs):
    config = PlantConfig.simulation()
    design = ExperimentDesign()
    factory = plant_respond_factory(platform, config, IDENTIFICATION_GAIN, ramp_speed=RAMP,
                                    hold_gain=HOLD_GAIN, hold_damping=HOLD_DAMPING,
                                    start_offset=0.5 * RAMP * design.duration_s)
    return identify_platform(factory, IDENTIFICATION_GAIN, spool_constants(config), design=design,
                             ramp_speed=RAMP, options=FitOptions(loop="sampled"), legs=legs,
                             system="simulation", progress=None), config


def check(platform, pid, config):
    split = linear_split(platform, build_symbolic_model(platform), NominalCylinder())
    omega = pid.table("omega_n")
    for (j, d), result in pid.results.items():
        col = ("expansion", "retraction").index(d)
        wn, z, g = coupled_loop_prediction(platform, config, IDENTIFICATION_GAIN, j, d,
                                           hold_gain=HOLD_GAIN, hold_damping=HOLD_DAMPING)
        # the experiment identifies what the linearized coupled platform predicts ...
        assert result.fit.omega_n == pytest.approx(wn, rel=0.03)
        assert result.fit.zeta == pytest.approx(z, rel=0.04)
        assert result.fit.gain == pytest.approx(g, rel=0.03)
        k = IDENTIFICATION_GAIN * spool_constants(config)[j, col]
        assert result.physical.m_tl == pytest.approx(k / (g * wn**2), rel=0.04)
        # ... which is Eq. 25's decoupled model shifted by the holding legs' compliance (the
        # static gain takes the gravity stiffness out): C_TL within 8 %, M_TL 3-10 % above
        assert result.physical.c_tl == pytest.approx(split.nominal.c_tl[j, col], rel=0.08)
        assert 1.03 < result.physical.m_tl / split.nominal.m_tl[j, col] < 1.13
    for j in {j for j, _ in pid.results}:
        # Eq. 26: one K_SV, the same loop both ways (the former K_SV switch gave 0.673); the
        # 3.4 % between directions is the ramp's operating point (moving out / in, from either
        # side of home), which the prediction at home does not contain
        ratio = (omega[j, 1] / omega[j, 0]) ** 2
        assert ratio == pytest.approx(1.0, rel=0.05)


def test_identification_on_simulation_plant_one_leg(platform):
    pid, config = identify_legs(platform, (2,))
    check(platform, pid, config)


@pytest.mark.slow
def test_identification_on_simulation_plant_all_legs(platform):
    pid, config = identify_legs(platform, tuple(range(6)))
    check(platform, pid, config)


def test_locked_legs_without_gravity_give_the_split(platform):
    """The prediction's limit (locked holding legs, no gravity) is Eq. 25's M_TL, C_TL."""
    import dataclasses
    import pinocchio as pin
    plat = dataclasses.replace(platform, model=pin.Model(platform.model))
    plat.model.gravity.linear[:] = 0.0
    assert np.abs(gravity_stiffness(plat)).max() < 1e-6
    config = PlantConfig.simulation()
    # holding legs locked: 7.2e6 V/m, 6.5e8 N/m at K_SV = 90.9 N/V
    wn, z, g = coupled_loop_prediction(plat, config, IDENTIFICATION_GAIN, 0, "expansion", hold_gain=7.2e6)
    assert g == pytest.approx(1.0, abs=2e-3)
    K = IDENTIFICATION_GAIN * config.cylinder.k_sv_expansion
    split = linear_split(plat, build_symbolic_model(plat), config.cylinder)
    assert K / wn**2 == pytest.approx(split.nominal.m_tl[0, 0], rel=2e-3)
    assert 2 * z * wn * K / wn**2 == pytest.approx(split.nominal.c_tl[0, 0], rel=2e-3)
