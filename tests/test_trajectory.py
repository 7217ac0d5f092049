"""Reference motions: derivatives consistent with positions, inside the stroke, errors."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.exceptions import InputError
from stewart_dyn.trajectory import LegReference, paper_roll_translation, pose_sine, smooth_start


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
