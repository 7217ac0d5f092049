"""Identification on the experiment plant (issue 15): the proportional-valve rig is second
order in band like the paper's Table 1, identified as the linearized plant predicts; the
servo-valve rig is first order there and prints as "not identified (reason)"."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.hydraulics.valves import (PROPORTIONAL_MAIN_POLE, PROPORTIONAL_PILOT_POLE,
                                           proportional_valve)
from stewart_dyn.identification import (ExperimentDesign, FitOptions, identify_platform,
                                        load_identification, write_outputs)
from stewart_dyn.identification.linearized import linearized_loop_prediction
from stewart_dyn.identification.on_plant import (coupled_loop_prediction, plant_respond_factory,
                                                 spool_constants)
from stewart_dyn.identification.testsystems import TABLE1
from stewart_dyn.sim.loop_delay import NO_DELAY
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.model.split import EXPERIMENT_GAIN, IDENTIFICATION_GAIN

RAMP, HOLD_DAMPING = 0.015, 0.6


def identify_rig(platform, valve: str, legs=(0,), directions=("expansion", "retraction")):
    config = PlantConfig.for_evaluation("experiment", valve=valve)
    design = ExperimentDesign()
    factory = plant_respond_factory(platform, config, EXPERIMENT_GAIN, ramp_speed=RAMP,
                                    hold_gain=EXPERIMENT_GAIN, hold_damping=HOLD_DAMPING,
                                    start_offset=0.5 * RAMP * design.duration_s)
    pid = identify_platform(factory, EXPERIMENT_GAIN, spool_constants(config), design=design,
                            ramp_speed=RAMP, options=FitOptions(loop="sampled", delay=1), legs=legs,
                            directions=directions, system=f"experiment plant, {valve} valve",
                            progress=None)
    return pid, config


def test_proportional_valve_is_two_lags():
    """The preset's spool: poles at the main stage's 22 1/s and the pilot's 300 1/s."""
    p = proportional_valve()
    w, z = p.valve_natural_frequency, p.valve_damping
    poles = sorted(w * (z + s * math.sqrt(z * z - 1.0)) for s in (-1.0, 1.0))
    assert poles == pytest.approx([PROPORTIONAL_MAIN_POLE, PROPORTIONAL_PILOT_POLE], rel=1e-12)


def test_linearized_prediction_reproduces_the_hand_built_coupled_loop(platform):
    """A second formulation: the compiled model linearized and closed by the sampled P-D
    loops (no delay) against the Eq. 24 model built by hand (continuous loops)."""
    config = PlantConfig.for_evaluation("simulation", NO_DELAY)
    for direction in ("expansion", "retraction"):
        lin = linearized_loop_prediction(platform, config, IDENTIFICATION_GAIN, 0, direction,
                                         hold_gain=60.0, hold_damping=HOLD_DAMPING)
        hand = coupled_loop_prediction(platform, config, IDENTIFICATION_GAIN, 0, direction,
                                       hold_gain=60.0, hold_damping=HOLD_DAMPING)
        assert lin[0] == pytest.approx(hand[0], rel=0.01)
        assert lin[1] == pytest.approx(hand[1], rel=0.025)
        assert lin[2] == pytest.approx(hand[2], rel=0.01)


def test_proportional_rig_identifies_as_table1(platform, tmp_path):
    pid, config = identify_rig(platform, "proportional")
    omega = {}
    for (j, d), result in pid.results.items():
        assert result.ok, result.flags
        wn, z, g = linearized_loop_prediction(platform, config, EXPERIMENT_GAIN, j, d,
                                              hold_gain=EXPERIMENT_GAIN, hold_damping=HOLD_DAMPING)
        # what the linearized plant (valve, orifices, chambers, friction, coupled platform) predicts
        assert result.fit.omega_n == pytest.approx(wn, rel=0.015)
        assert result.fit.zeta == pytest.approx(z, rel=0.02)
        assert result.fit.gain == pytest.approx(g, rel=0.01)
        # ... lies in the paper's Table 1 ranges (over all its rows)
        paper = np.array(list(TABLE1.values()))
        assert 13.0 <= result.fit.omega_n <= 16.0 and 0.65 <= result.fit.zeta <= 0.85
        assert paper[:, 2].min() <= result.physical.m_tl <= paper[:, 2].max()
        assert paper[:, 3].min() <= result.physical.c_tl <= paper[:, 3].max()
        # C_TL / M_TL sits at the valve's main-stage pole (within the pilot's and the oil's share):
        # built in, since that pole was chosen to match Table 1 and K_SV rests on an assumed C_A
        assert result.physical.c_tl / result.physical.m_tl == pytest.approx(PROPORTIONAL_MAIN_POLE, rel=0.12)
        omega[d] = result.fit.omega_n
    # omega_n^2 ~ K_p K_v p1: the direction ratio is the valve's velocity-gain ratio
    cyl = config.equivalent_cylinder
    assert (omega["retraction"] / omega["expansion"]) ** 2 == pytest.approx(
        cyl.retraction_velocity_ratio, rel=0.03)
    files = write_outputs(pid, tmp_path, plots=False, progress=None)
    assert "not identified" not in files["table_md"].read_text()


def test_servo_rig_prints_not_identified(platform, tmp_path):
    """The servo valve makes the loop first order in band: no value is written for it."""
    pid, _ = identify_rig(platform, "servo", directions=("expansion",))
    result = pid.results[(0, "expansion")]
    assert "out_of_range" in result.flags and "outside the measured band" in result.not_identified
    assert result.summary().startswith("not identified (")
    record = result.to_record()
    assert record["identified"] is False and "omega_n" not in record and "m_tl" not in record
    files = write_outputs(pid, tmp_path, plots=False, progress=None)
    md = files["table_md"].read_text()
    assert "| 1 | expansion | not identified (a pole of the fit lies outside the measured band) |" in md
    csv_text = files["table_csv"].read_text()
    assert ",False," in csv_text and "e+" not in csv_text
    with pytest.raises(ConfigurationError, match=r"leg1.expansion was not identified \(a pole"):
        load_identification(files["toml"], allow_flagged=True)
