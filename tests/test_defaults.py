"""Defaults in one place (issue 14, item 6): one mapping keyed ``module.param``, set,
reset and overridden in a ``with`` block; the kinematics resolve argument -> defaults."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_poses
from stewart_dyn.core import defaults as dflt
from stewart_dyn.model import kinematics as kin
from stewart_dyn.core.exceptions import ConfigurationError, ForwardKinematicsError, SingularityError

KEYS = {"kinematics.fk_tolerance", "kinematics.fk_max_iterations", "kinematics.singular_condition",
        "plant.divergence_bound", "simulate.block"}


@pytest.fixture(autouse=True)
def _factory_defaults():
    dflt.reset_defaults()
    yield
    dflt.reset_defaults()


def test_the_mapping_holds_the_factory_values_of_the_former_constants():
    assert set(dflt.defaults) == KEYS
    assert dflt.defaults["kinematics.fk_tolerance"] == kin.FK_TOLERANCE == 1e-12
    assert dflt.defaults["kinematics.fk_max_iterations"] == kin.FK_MAX_ITERATIONS == 25
    assert dflt.defaults["kinematics.singular_condition"] == kin.SINGULAR_CONDITION == 1e6
    assert dflt.defaults["plant.divergence_bound"] == 1e9
    assert dflt.defaults["simulate.block"] == 8


def test_overriding_the_fk_tolerance_changes_iterations_and_residual(platform):
    l = platform.inverse_kinematics(random_poses(platform, 50, seed=30))
    tight = kin.forward_kinematics_report(platform, l)
    assert np.all(tight.residual < 1e-12)
    with dflt.override("kinematics", fk_tolerance=1e-4):
        loose = kin.forward_kinematics_report(platform, l)
    assert np.all(loose.residual < 1e-4) and loose.residual.max() > 1e-12
    assert np.all(loose.iterations <= tight.iterations) and loose.iterations.sum() < tight.iterations.sum()
    # the keyword gives the same as the default, and the pose stays within the tolerance
    per_call = platform.forward_kinematics_report(l, tol=1e-4)
    np.testing.assert_array_equal(per_call.iterations, loose.iterations)
    np.testing.assert_array_equal(per_call.pose, loose.pose)
    np.testing.assert_allclose(platform.inverse_kinematics(loose.pose), l, atol=1e-4)
    # restored after the block
    again = kin.forward_kinematics_report(platform, l)
    np.testing.assert_array_equal(again.iterations, tight.iterations)
    np.testing.assert_array_equal(again.pose, tight.pose)


def test_report_of_one_pose_is_scalars_and_forward_kinematics_is_its_pose(platform):
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=31)[0])
    report = platform.forward_kinematics_report(l)
    assert isinstance(report.iterations, int) and isinstance(report.residual, float)
    assert 0 < report.iterations <= 8 and report.residual < 1e-12
    np.testing.assert_array_equal(report.pose, platform.forward_kinematics(l))
    q, iterations, residual = report          # a NamedTuple
    assert (iterations, residual) == (report.iterations, report.residual)


def test_the_context_manager_restores_also_after_an_error():
    with pytest.raises(RuntimeError):
        with dflt.override("kinematics", fk_tolerance=1e-6, fk_max_iterations=3) as values:
            assert values["kinematics.fk_tolerance"] == 1e-6
            assert dflt.defaults["kinematics.fk_max_iterations"] == 3
            raise RuntimeError("inside")
    assert dflt.defaults["kinematics.fk_tolerance"] == 1e-12
    assert dflt.defaults["kinematics.fk_max_iterations"] == 25


def test_nested_overrides_restore_in_order():
    with dflt.override("kinematics", fk_tolerance=1e-6):
        with dflt.override("kinematics", fk_tolerance=1e-3):
            assert dflt.defaults["kinematics.fk_tolerance"] == 1e-3
        assert dflt.defaults["kinematics.fk_tolerance"] == 1e-6
    assert dflt.defaults["kinematics.fk_tolerance"] == 1e-12


def test_set_defaults_and_reset_defaults(platform):
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=32)[0])
    dflt.set_defaults("kinematics", fk_max_iterations=1)
    with pytest.raises(ForwardKinematicsError, match="did not converge in 1 iterations"):
        platform.forward_kinematics(l)
    platform.forward_kinematics(l, max_iterations=25)    # the keyword wins over the default
    dflt.reset_defaults()
    assert dict(dflt.defaults) == dict(dflt.FACTORY)
    platform.forward_kinematics(l)


def test_the_singularity_threshold_applies_to_kinematics_and_dynamics(platform):
    """The workspace's cond(J) is 2.6-3.2: a threshold of 2 makes every pose singular."""
    home, zero = platform.home_pose, np.zeros(6)
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=33)[0])   # Newton from home
    with dflt.override("kinematics", singular_condition=2.0):
        with pytest.raises(SingularityError, match=r"> 2e\+00"):
            platform.forward_kinematics(l)
        with pytest.raises(SingularityError, match="singular"):
            platform.inverse_dynamics(home, zero, zero)
        with pytest.raises(SingularityError, match="singular"):
            platform.leg_space_dynamics(home, zero)
        platform.forward_kinematics(l, singular_condition=1e6)
    platform.inverse_dynamics(home, zero, zero)
    platform.forward_kinematics(l)
    with pytest.raises(SingularityError):
        platform.forward_kinematics(l, singular_condition=2.0)


@pytest.mark.parametrize("call, match", [
    (lambda: dflt.set_defaults("kinematics", fk_tolerance=0.0), r"positive finite length in m, e.g. 1e-12, got 0.0"),
    (lambda: dflt.set_defaults("kinematics", fk_tolerance=float("nan")), "positive finite"),
    (lambda: dflt.set_defaults("kinematics", fk_max_iterations=2.5), r"integer >= 1, e.g. 25"),
    (lambda: dflt.set_defaults("kinematics", fk_max_iterations=True), r"integer >= 1"),
    (lambda: dflt.set_defaults("kinematics", singular_condition=0.5), r"> 1, e.g. 1e6"),
    (lambda: dflt.set_defaults("simulate", block=0), r"integer >= 1, e.g. 8"),
    (lambda: dflt.set_defaults("kinematics", fk_tol=1e-9), r"unknown default 'kinematics.fk_tol'; the defaults are"),
    (lambda: dflt.defaults.__setitem__("plant.divergence_bound", -1.0), "positive finite magnitude"),
    (lambda: dflt.defaults["nope.key"], "unknown default 'nope.key'"),
    (lambda: dflt.defaults.pop("simulate.block"), "cannot be deleted"),
    (lambda: dflt.override("kinematics", fk_tolerance=-1).__enter__(), "positive finite"),
])
def test_bad_keys_and_values_raise_naming_a_value_that_passes(call, match):
    with pytest.raises(ConfigurationError, match=match):
        call()
    assert dict(dflt.defaults) == dict(dflt.FACTORY)


def test_a_bad_keyword_names_the_argument(platform):
    with pytest.raises(ConfigurationError, match=r"tol \(default 'kinematics.fk_tolerance'\) must be"):
        platform.forward_kinematics(platform.mid_stroke_lengths, tol=-1e-9)
    with pytest.raises(ConfigurationError, match=r"max_iterations \(default .*\) must be an integer"):
        kin.forward_kinematics(platform, platform.mid_stroke_lengths, max_iterations=0)


def test_a_failed_set_changes_nothing():
    with pytest.raises(ConfigurationError):
        dflt.set_defaults("kinematics", fk_tolerance=1e-9, fk_max_iterations=0)
    assert dflt.defaults["kinematics.fk_tolerance"] == 1e-12


def test_closed_loop_block_default_is_read_from_the_defaults(platform):
    from stewart_dyn.control.leg_pd import leg_pd_controller
    from stewart_dyn.sim.plant import PlantConfig
    from stewart_dyn.sim.simulate import ClosedLoop
    parts = (platform, PlantConfig.simulation(), leg_pd_controller())
    assert ClosedLoop(*parts, chunk=10).block == 8
    with dflt.override("simulate", block=3):
        assert ClosedLoop(*parts, chunk=10).block == 3
        assert ClosedLoop(*parts, chunk=10, block=5).block == 5
