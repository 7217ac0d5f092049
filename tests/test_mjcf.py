"""The exported MJCF in MuJoCo: the same forward dynamics as ours within 1 %."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_states
from stewart_dyn.cli import main
from stewart_dyn.mjcf import mjcf_string, mujoco_state, pose_acceleration_from_mujoco

mujoco = pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def mj(platform):
    model = mujoco.MjModel.from_xml_string(mjcf_string(platform))
    return model, mujoco.MjData(model)


def test_mujoco_forward_dynamics_agree_within_1_percent(platform, mj):
    model, data = mj
    assert (model.nq, model.nv, model.neq, model.nu) == (25, 24, 6, 6)
    q, qd = random_states(platform, 50, seed=31)
    forces = np.random.default_rng(32).normal(400.0, 1500.0, size=(50, 6))
    worst = 0.0
    for k in range(len(q)):
        data.qpos[:], data.qvel[:] = mujoco_state(platform, model, q[k], qd[k])
        data.ctrl[:] = forces[k]
        mujoco.mj_forward(model, data)
        ours = platform.forward_dynamics(q[k], qd[k], forces[k])
        theirs = pose_acceleration_from_mujoco(platform, q[k], qd[k], data.qacc[:6])
        worst = max(worst, np.linalg.norm(theirs - ours) / np.linalg.norm(ours))
        assert np.abs(data.efc_pos).max() < 1e-10          # the state closes every loop
    assert worst < 0.01, worst


def test_home_is_qpos0_and_holds_statically(platform, mj):
    model, data = mj
    mujoco.mj_resetData(model, data)
    data.ctrl[:] = platform.inverse_dynamics(platform.home_pose, np.zeros(6), np.zeros(6))
    mujoco.mj_forward(model, data)
    assert np.abs(data.qacc).max() < 5e-3      # m/s^2, rad/s^2: 0.05 % of g (soft constraints)


def test_cli_export_writes_a_loadable_file(tmp_path, capsys):
    out = tmp_path / "stewart.xml"
    assert main(["export-mjcf", str(out)]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).neq == 6
    assert str(out) in capsys.readouterr().out
