"""Kinematics: IK/FK round trip, Jacobian and Jdot qd against finite differences, errors."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_poses, random_states
from stewart_dyn import kinematics as kin
from stewart_dyn.exceptions import (ForwardKinematicsError, InputError, SingularityError,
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
    from stewart_dyn.dynamics import tree_configuration
    for q in random_poses(platform, 20, seed=3):
        pin.framesForwardKinematics(platform.model, platform.data, tree_configuration(platform, q))
        for j in range(6):
            top = platform.data.oMf[int(platform.top_frame_ids[j])].translation
            anchor = platform.data.oMf[int(platform.anchor_frame_ids[j])].translation
            np.testing.assert_allclose(top, anchor, atol=1e-12)


def test_ik_fk_round_trip_1000_poses(platform):
    q = random_poses(platform, 1000, seed=1)
    l = platform.inverse_kinematics(q)
    q_fk, iterations = kin.forward_kinematics(platform, l, return_iterations=True)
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
    monkeypatch.setattr(kin, "FK_MAX_ITERATIONS", 1)
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=9)[0])
    with pytest.raises(ForwardKinematicsError, match="did not converge in 1 iterations"):
        platform.forward_kinematics(l)
