"""Kinematics: IK/FK round trip, Jacobian and Jdot qd against finite differences, errors."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_poses, random_states
from stewart_dyn.model import kinematics as kin
from stewart_dyn.core.defaults import defaults
from stewart_dyn.core.exceptions import (ForwardKinematicsError, InputError, SingularityError,
                                    WorkspaceError)


def test_home_pose_is_mid_stroke(platform):
    l = platform.inverse_kinematics(platform.home_pose)
    np.testing.assert_allclose(l, platform.mid_stroke_lengths, atol=1e-12)
    np.testing.assert_allclose(platform.home_pose[[0, 1, 3, 4, 5]], 0.0, atol=1e-10)
    assert platform.home_pose[2] == pytest.approx(1.0, abs=1e-9)   # URDF design: 1.0 m


def test_anchors_match_design_radii(platform):
    np.testing.assert_allclose(np.linalg.norm(platform.base_anchors[:, :2], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(platform.platform_anchors[:, :2], axis=1), 0.6, atol=1e-12)
    np.testing.assert_allclose(np.diff(platform.stroke, axis=1), 0.5, atol=1e-12)


def test_ik_matches_pinocchio_frames(platform):
    """IK agrees with the URDF tree: the leg top sits on the platform anchor at theta = phi(q)."""
    import pinocchio as pin
    from stewart_dyn.model.dynamics import tree_configuration
    data = platform.create_data()
    for q in random_poses(platform, 20, seed=3):
        pin.framesForwardKinematics(platform.model, data, tree_configuration(platform, q))
        for j in range(6):
            top = data.oMf[int(platform.top_frame_ids[j])].translation
            anchor = data.oMf[int(platform.anchor_frame_ids[j])].translation
            np.testing.assert_allclose(top, anchor, atol=1e-12)


def test_ik_fk_round_trip_1000_poses(platform):
    q = random_poses(platform, 1000, seed=1)
    l = platform.inverse_kinematics(q)
    q_fk, iterations, _ = kin.forward_kinematics_report(platform, l)
    np.testing.assert_allclose(q_fk, q, atol=1e-10)
    np.testing.assert_allclose(platform.inverse_kinematics(q_fk), l, atol=1e-12)
    counts = np.bincount(iterations)
    print("FK iteration counts (iterations: poses):", dict(enumerate(counts.tolist())))
    assert np.percentile(iterations, 95) <= 6
    assert iterations.max() <= 8


def test_jacobian_against_finite_differences(platform):
    eps = 1e-6
    for q in random_poses(platform, 30, seed=2):
        J = platform.jacobian(q)
        J_fd = np.column_stack([(platform.inverse_kinematics(q + eps * e)
                                 - platform.inverse_kinematics(q - eps * e)) / (2 * eps)
                                for e in np.eye(6)])
        np.testing.assert_allclose(J, J_fd, atol=1e-8)


def test_jacobian_dot_against_finite_differences(platform):
    eps = 1e-6
    q, qd = random_states(platform, 30, seed=4)
    for qi, qdi in zip(q, qd):
        jd = platform.jacobian_dot_times_qd(qi, qdi)
        jd_fd = (platform.jacobian(qi + eps * qdi) - platform.jacobian(qi - eps * qdi)) / (2 * eps) @ qdi
        np.testing.assert_allclose(jd, jd_fd, atol=1e-7)


def test_batched_equals_single(platform):
    q, qd = random_states(platform, 5, seed=5)
    np.testing.assert_allclose(platform.jacobian(q), np.stack([platform.jacobian(x) for x in q]))
    np.testing.assert_allclose(platform.jacobian_dot_times_qd(q, qd),
                               np.stack([platform.jacobian_dot_times_qd(a, b) for a, b in zip(q, qd)]))


def test_leg_joint_jacobian_against_finite_differences(platform):
    eps = 1e-6
    for q in random_poses(platform, 10, seed=6):
        S = kin.leg_joint_jacobian(platform, q)
        S_fd = np.stack([(kin.leg_joint_positions(platform, q + eps * e)
                          - kin.leg_joint_positions(platform, q - eps * e)) / (2 * eps)
                         for e in np.eye(6)], axis=-1)
        np.testing.assert_allclose(S, S_fd, atol=1e-8)


def test_nan_pose_is_rejected(platform):
    q = platform.home_pose.copy()
    q[4] = np.nan
    with pytest.raises(InputError, match=r"pose q has a non-finite entry at index \[4\]"):
        platform.inverse_kinematics(q)


def test_wrong_shape_is_rejected(platform):
    with pytest.raises(InputError, match=r"shape \(6,\) or \(N, 6\)"):
        platform.jacobian(np.zeros(5))


def test_out_of_stroke_length_names_leg_and_range(platform):
    l = platform.mid_stroke_lengths.copy()
    l[2] = platform.stroke[2, 1] + 0.01
    with pytest.raises(WorkspaceError, match=r"leg3 length .* outside its stroke \[0.95"):
        platform.forward_kinematics(l)


def test_fk_raises_on_singularity(platform):
    """Starting Newton at a singular pose (legs folded flat) gives SingularityError."""
    q0 = platform.home_pose.copy()
    q0[2] = 0.0  # platform in the base plane: every leg horizontal, J rank-deficient
    with pytest.raises(SingularityError, match="singular"):
        platform.forward_kinematics(platform.mid_stroke_lengths, q0=q0)


def test_fk_raises_when_not_converging(platform, monkeypatch):
    monkeypatch.setitem(defaults, "kinematics.fk_max_iterations", 1)
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=9)[0])
    with pytest.raises(ForwardKinematicsError, match="did not converge in 1 iterations"):
        platform.forward_kinematics(l)


def test_fk_raises_on_singular_row_of_a_batch_of_starts(platform):
    """One singular starting pose among several (no common start) raises."""
    l = platform.inverse_kinematics(random_poses(platform, 5, seed=11))
    q0 = np.tile(platform.home_pose, (5, 1))
    q0[3, 2] = 0.0
    with pytest.raises(SingularityError, match="singular"):
        kin.forward_kinematics(platform, l, q0=q0)


def test_fk_raises_near_but_not_at_a_singularity(platform):
    """cond(J) = 1.14e6 (platform 1 um above the base plane) is above the 1e6 rule."""
    q0 = platform.home_pose.copy()
    q0[2] = 1e-6
    assert 1e6 < np.linalg.cond(platform.jacobian(q0)) < 2e6
    with pytest.raises(SingularityError, match=r"cond 1.14e\+06 > 1e\+06"):
        platform.forward_kinematics(platform.mid_stroke_lengths, q0=q0)
    q0[2] = 2e-6   # cond 5.7e5: allowed, Newton goes on (and converges)
    q = platform.forward_kinematics(platform.mid_stroke_lengths, q0=q0)
    np.testing.assert_allclose(platform.inverse_kinematics(q), platform.mid_stroke_lengths, atol=1e-12)


def _raises_by_svd_at_every_iterate(plat, l) -> bool:
    """The rule as first written: Newton from home, np.linalg.cond(J) at every iterate."""
    q = plat.home_pose.copy()
    for _ in range(defaults["kinematics.fk_max_iterations"]):
        res = plat.inverse_kinematics(q) - l
        if np.max(np.abs(res)) < defaults["kinematics.fk_tolerance"]:
            return False
        J = plat.jacobian(q)
        if np.linalg.cond(J) > defaults["kinematics.singular_condition"]:
            return True
        q = q - np.linalg.solve(J, res)
    raise AssertionError("reference Newton did not converge")


def test_fk_singularity_rule_equals_svd_at_every_iterate(platform, monkeypatch):
    """With the threshold lowered into the workspace's cond range (2.6-3.2), the batched
    test raises for exactly the poses for which an SVD at every iterate would."""
    monkeypatch.setitem(defaults, "kinematics.singular_condition", 2.9)
    l = platform.inverse_kinematics(random_poses(platform, 40, seed=12))
    expected = [_raises_by_svd_at_every_iterate(platform, li) for li in l]
    assert 5 < sum(expected) < 35
    for li, raises in zip(l, expected):
        if raises:
            with pytest.raises(SingularityError):
                kin.forward_kinematics(platform, li)
        else:
            kin.forward_kinematics(platform, li)
    with pytest.raises(SingularityError):   # the whole batch: some poses are singular
        kin.forward_kinematics(platform, l)


@pytest.mark.parametrize("cond", [1e3, 4e5, 9.9e5, 1.01e6, 1e9, np.inf])
def test_weyl_certificate_raises_iff_cond_above_threshold(cond, monkeypatch):
    """Bounds carried from a nearby J give the cond > 1e6 rule; SVD only where unsure."""
    rng = np.random.default_rng(7)
    U, _, Vt = np.linalg.svd(rng.normal(size=(6, 6)))
    s = np.geomspace(1.0, 1.0 / cond if np.isfinite(cond) else 1e-3, 6)
    s[-1] = 0.0 if np.isinf(cond) else s[-1]
    J = (U * s) @ Vt
    J_prev = J + 1e-12 * rng.normal(size=(6, 6))
    bounds = np.linalg.svd(J_prev, compute_uv=False)[[0, -1]][:, None]
    svd_calls = []
    exact = kin._exact_singular_range
    monkeypatch.setattr(kin, "_exact_singular_range",
                        lambda J, q, *limit: svd_calls.append(J.shape[-1]) or exact(J, q, *limit))
    q = np.zeros((6, 1))
    if cond > kin.SINGULAR_CONDITION:
        with pytest.raises(SingularityError, match="singular"):
            kin._certified_singular_range(J[..., None], J_prev[..., None], bounds, q)
    else:
        b = kin._certified_singular_range(J[..., None], J_prev[..., None], bounds, q)
        sv = np.linalg.svd(J, compute_uv=False)
        assert b[0, 0] >= sv[0] and b[1, 0] <= sv[-1]
    assert len(svd_calls) == (cond > kin.CERTIFY_FRACTION * kin.SINGULAR_CONDITION)
