"""The exported MJCF in MuJoCo: the same forward dynamics as ours within 1 %."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_states
from stewart_dyn.cli import main
from stewart_dyn.model.mjcf import mjcf_string, mujoco_state, pose_acceleration_from_mujoco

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


# -- the stroke as joint limits, clean numbers, the CLI's default path (issue 12) -------------
def test_prismatic_joints_carry_the_stroke_as_limits(platform, mj):
    import xml.etree.ElementTree as ET
    model, _ = mj
    root = ET.fromstring(mjcf_string(platform))
    joints = {j.get("name"): j for j in root.iter("joint")}
    for j in range(6):
        slide = joints[f"leg{j + 1}_prismatic"]
        assert slide.get("type") == "slide" and slide.get("limited") == "true"
        lo, hi = map(float, slide.get("range").split())
        # the slide coordinate is the leg length relative to mid-stroke
        assert hi - lo == pytest.approx(platform.stroke[j, 1] - platform.stroke[j, 0], abs=1e-12)
        jid = model.joint(f"leg{j + 1}_prismatic").id
        assert model.jnt_limited[jid] == 1
        np.testing.assert_allclose(model.jnt_range[jid], [lo, hi])
        hinges = [v for k, v in joints.items() if k.startswith(f"leg{j + 1}_") and v.get("type") == "hinge"]
        assert len(hinges) == 2 and all(h.get("limited") == "false" for h in hinges)   # U-joints free


def test_numbers_carry_no_round_off_noise(platform):
    import re
    text = mjcf_string(platform)
    numbers = [float(x) for x in re.findall(r"(?<![\w.])[-+]?\d+\.?\d*(?:e[-+]?\d+)?(?![\w.])", text)]
    assert numbers and all(x == 0.0 or abs(x) >= 1e-12 for x in numbers)
    assert "e-13" not in text and "e-14" not in text and "-0 " not in text and '"-0"' not in text


def _drive_leg1(xml: str, platform, force: float, steps: int = 1500):
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    hold = platform.inverse_dynamics(platform.home_pose, np.zeros(6), np.zeros(6))
    adr = model.joint("leg1_prismatic").qposadr[0]
    trace = []
    for _ in range(steps):
        data.ctrl[:] = hold
        data.ctrl[0] += force
        mujoco.mj_step(model, data)
        trace.append(data.qpos[adr])
    return np.array(trace), model.jnt_range[model.joint("leg1_prismatic").id]


@pytest.mark.parametrize("force", [20e3, -20e3])
def test_mujoco_enforces_the_stroke(platform, force):
    """20 kN on leg 1 for 1.5 s drives it into its end stop: without limits it leaves the
    0.5 m stroke by metres; with them it overshoots by < 1 cm on impact (soft constraint)
    and rests within 10 um of the stop."""
    xml = mjcf_string(platform)
    free, (lo, hi) = _drive_leg1(xml.replace('limited="true"', 'limited="false"'), platform, force)
    assert free.max() > hi + 0.1 if force > 0 else free.min() < lo - 0.1
    limited, _ = _drive_leg1(xml, platform, force)
    assert np.all(np.isfinite(limited))
    assert lo - 0.01 <= limited.min() and limited.max() <= hi + 0.01
    stop = hi if force > 0 else lo
    assert abs(limited[-1] - stop) < 1e-5 and np.abs(limited[-200:] - stop).max() < 1e-5


def test_cli_export_defaults_into_results(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["export-mjcf"]) == 0
    out = tmp_path / "results" / "stewart_platform.xml"
    assert out.is_file() and not (tmp_path / "stewart_platform.xml").exists()
    assert mujoco.MjModel.from_xml_path(str(out)).neq == 6
    assert "results/stewart_platform.xml" in capsys.readouterr().out


def test_cli_export_to_an_unwritable_place_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert main(["export-mjcf", str(blocker / "sub" / "model.xml")]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stewart-dyn export-mjcf: error: ") and str(blocker) in err[0]
    assert "Traceback" not in captured.err
