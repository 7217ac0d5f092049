"""Labelled rollout results and keyword-only rollout APIs (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.control.leg_pd import leg_pd_controller
from stewart_dyn.core.exceptions import InputError
from stewart_dyn.sim.plant import PlantConfig
from stewart_dyn.sim.state_layout import INPUT_WIDTH, StateLayout, plant_state_labels
from stewart_dyn.sim.simulate import ClosedLoop
from stewart_dyn.core.status import Status
from stewart_dyn.model.trajectory import hold


def test_state_labels_name_every_state_entry():
    sim, exp = PlantConfig.simulation(), PlantConfig.experiment()
    assert len(plant_state_labels(sim)) == 12 + sim.n_cylinder_states == 12      # Eq. 26: none
    assert len(plant_state_labels(exp)) == 12 + exp.n_cylinder_states
    assert plant_state_labels(exp)[12:16] == ("xv.leg1", "xv_dot.leg1", "p_a.leg1", "p_b.leg1")
    assert len(set(plant_state_labels(exp))) == len(plant_state_labels(exp))
    lay = StateLayout(18, 3, 5)
    rec = lay.record_slices(2)
    assert [rec[k].stop - rec[k].start for k in rec] == [6, 6, 6, 6, 2, 18, 1, 1]
    assert INPUT_WIDTH == 30                 # r = [l_d, ld_d, ldd_d, f_g] (24) and the noise (6)


def test_result_reads_states_by_name(platform):
    cmd = np.zeros(6)
    loop = ClosedLoop(platform, PlantConfig.simulation(), leg_pd_controller(20.0, 0.5, feedforward=cmd),
                      block=1)
    res = loop.run(hold(platform, np.arange(0.0, 0.2, 0.01)), seed=0)
    np.testing.assert_array_equal(res.state("q.z"), res.x[..., 2])
    np.testing.assert_array_equal(res.state("qd.gamma"), res.x[..., 11])   # Eq. 26: no cylinder state
    assert res.outcomes == [Status.OK] and res.status_text() == ["ok"]
    with pytest.raises(InputError, match=r"unknown plant state 'q.w'.*'q.x'"):
        res.state("q.w")


def test_rollout_tuning_knobs_are_keyword_only(platform):
    parts = (platform, PlantConfig.simulation(), leg_pd_controller())
    with pytest.raises(TypeError):
        ClosedLoop(*parts, 50)                     # chunk by position
    loop = ClosedLoop(*parts, chunk=10, block=1)
    ref = hold(platform, np.arange(0.0, 0.1, 0.01))
    with pytest.raises(TypeError):
        loop.run(ref, None, None, 3)               # params, q0, seed by position
