"""Shared fixtures: the packaged platform and random states inside its workspace."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_dyn.platform import Platform

#: Half-ranges of the random poses around home: x, y, z (m), alpha, beta, gamma (rad).
WORKSPACE_HALF_RANGE = np.array([0.15, 0.15, 0.12, 0.15, 0.15, 0.2])


@pytest.fixture(scope="session")
def platform() -> Platform:
    return Platform.from_urdf()


def random_poses(plat: Platform, n: int, seed: int = 0) -> np.ndarray:
    """``n`` poses uniformly around home whose legs all lie inside the stroke."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = plat.home_pose + rng.uniform(-1, 1, size=(2 * n, 6)) * WORKSPACE_HALF_RANGE
        l = plat.inverse_kinematics(q)
        ok = np.all((l > plat.stroke[:, 0] + 0.01) & (l < plat.stroke[:, 1] - 0.01), axis=1)
        out.extend(q[ok])
    return np.array(out[:n])


def random_states(plat: Platform, n: int, seed: int = 0):
    """Poses in the workspace with rates of about 0.3 m/s and 0.5 rad/s."""
    rng = np.random.default_rng(seed + 1000)
    q = random_poses(plat, n, seed)
    qd = rng.normal(size=(n, 6)) * np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    return q, qd
