"""Reference motions: derivatives consistent with positions, inside the stroke, errors."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.core.exceptions import InputError
from stewart_dyn.model.trajectory import LegReference, hold, paper_roll_translation, pose_sine, smooth_start


def test_paper_reference_is_consistent_and_inside_the_stroke(platform):
    ref = paper_roll_translation(platform)
    dt = ref.t[1] - ref.t[0]
    v = np.gradient(ref.position[0], dt, axis=0)
    a = np.gradient(ref.velocity[0], dt, axis=0)
    np.testing.assert_allclose(v[2:-2], ref.velocity[0, 2:-2], atol=2e-4)
    np.testing.assert_allclose(a[2:-2], ref.acceleration[0, 2:-2], atol=2e-2)  # jerk steps at the fade-in ends
    assert np.all(ref.position > platform.stroke[:, 0] + 0.1)
    assert np.all(ref.position < platform.stroke[:, 1] - 0.1)
    np.testing.assert_allclose(ref.position[0, 0], platform.mid_stroke_lengths, atol=1e-12)
    np.testing.assert_allclose(ref.velocity[0, 0], 0.0, atol=1e-15)


def test_smooth_start_is_c2():
    t = np.linspace(-0.5, 1.5, 2001)
    w, wd, wdd = smooth_start(t, 1.0)
    assert w[0] == 0 and w[-1] == 1
    np.testing.assert_allclose(np.gradient(w, t)[5:-5], wd[5:-5], atol=1e-3)
    np.testing.assert_allclose(np.gradient(wd, t)[5:-5], wdd[5:-5], atol=2e-2)


def test_pose_sine_batch_shapes(platform):
    t = np.arange(0, 1, 0.01)
    ref = pose_sine(platform, t, np.full((3, 6), 0.01), np.full((3, 6), 0.5))
    assert ref.stacked().shape == (3, 100, 24)


def test_bad_shapes_are_rejected():
    with pytest.raises(InputError, match=r"must have shape \(N, 5, 6\)"):
        LegReference(np.arange(5), np.zeros((5, 5)), np.zeros((5, 6)), np.zeros((5, 6)))


def test_holding_force_is_the_static_inverse_dynamics_and_travels_with_the_reference(platform):
    """f_g = J^-T G_P(q_d) of the CasADi model equals Pinocchio's inverse dynamics at rest
    (a second formulation); delayed, concatenate and stacked carry it; a reference built
    without poses holds no force."""
    ref = paper_roll_translation(platform, duration=2.0, hold=0.5)
    q = np.stack([platform.forward_kinematics(ref.position[0, k]) for k in (0, 80, 160, 250)])
    want = platform.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q))
    np.testing.assert_allclose(ref.holding_force[0, [0, 80, 160, 250]], want, rtol=1e-9)
    np.testing.assert_allclose(want[0], want[0, 0], rtol=1e-10)   # at home six legs share the weight alike
    assert want.min() > 0.0                                       # every leg pushes
    assert np.ptp(ref.holding_force[0], axis=0).max() > 5.0     # it changes with the pose
    np.testing.assert_allclose(hold(platform, ref.t).holding_force[0, -1], want[0], rtol=1e-9)
    late = ref.delayed(2)
    np.testing.assert_array_equal(late.holding_force[0, 2:], ref.holding_force[0, :-2])
    both = LegReference.concatenate([ref, late])
    np.testing.assert_array_equal(both.stacked()[1, :, 18:], late.holding_force[0])
    bare = LegReference(ref.t, ref.position, ref.velocity, ref.acceleration)
    np.testing.assert_array_equal(bare.holding_force, 0.0)
    with pytest.raises(InputError, match="holding_force must have shape"):
        LegReference(ref.t, ref.position, ref.velocity, ref.acceleration, np.zeros((len(ref.t), 5)))
