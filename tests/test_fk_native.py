"""Compiled one-pose forward kinematics: agreement with a Pinocchio Newton solver (a second
formulation), the project's exceptions, the compile cache, and the standalone C file."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import threading

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_poses
from stewart_dyn.core.defaults import defaults
from stewart_dyn.core.exceptions import ForwardKinematicsError, InputError, SingularityError, WorkspaceError
from stewart_dyn.model import fk_native
from stewart_dyn.model import kinematics as kin

pytestmark = pytest.mark.skipif(not fk_native.has_compiler(), reason="no C compiler")


def pinocchio_fk(plat, l, q=None, tol=1e-14):
    r"""Newton on the URDF tree: :math:`l_j = \lVert {}^0p_{b_j} - {}^0p_{u_j}\rVert` from
    Pinocchio's frame placements, :math:`J_j = u_j^T J^{lin}_{b_j}` from its frame
    Jacobians (LOCAL_WORLD_ALIGNED) on the pose joints."""
    model, data = plat.model, plat.create_data()
    q = plat.home_pose.copy() if q is None else q.copy()
    theta = np.zeros(model.nq)
    for _ in range(30):
        theta[plat.pose_v_index] = q
        pin.computeJointJacobians(model, data, theta)
        pin.updateFramePlacements(model, data)
        res, J = np.empty(6), np.empty((6, 6))
        for j in range(6):
            fid = int(plat.anchor_frame_ids[j])
            d = data.oMf[fid].translation - data.oMi[int(plat.leg_joint_ids[j, 0])].translation
            res[j] = np.linalg.norm(d) - l[j]
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            J[j] = d / np.linalg.norm(d) @ jac[:3, plat.pose_v_index]
        if np.max(np.abs(res)) < tol:
            return q
        q = q - np.linalg.solve(J, res)
    raise AssertionError("the Pinocchio Newton solver did not converge")


def test_compiled_fk_agrees_with_pinocchio_newton(platform):
    poses = random_poses(platform, 60, seed=31)
    for q_true, l in zip(poses, platform.inverse_kinematics(poses)):
        q = platform.forward_kinematics(l)
        np.testing.assert_allclose(q, pinocchio_fk(platform, l), rtol=0, atol=1e-10)
        np.testing.assert_allclose(q, q_true, rtol=0, atol=1e-10)
        assert fk_native.solve_status(platform, l)[0] == fk_native.STATUS["OK"]   # no fallback
        compiled, reference = platform.forward_kinematics_report(l), kin.forward_kinematics_report(platform, l)
        assert compiled.iterations == reference.iterations
        assert compiled.residual < defaults["kinematics.fk_tolerance"]


def test_one_pose_and_batch_paths_agree(platform):
    poses = random_poses(platform, 20, seed=32)
    l = platform.inverse_kinematics(poses)
    q0 = platform.home_pose + 0.01
    one = np.array([platform.forward_kinematics(li, q0=q0) for li in l])
    np.testing.assert_allclose(one, kin.forward_kinematics(platform, l, q0=q0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(platform.forward_kinematics(l), poses, rtol=0, atol=1e-10)


def _same_error(plat, l, exc, **kw):
    """The compiled path fails with a status and raises what the numpy path raises."""
    with pytest.raises(exc) as numpy_error:
        kin.forward_kinematics(plat, l, **kw)
    with pytest.raises(exc) as compiled_error:
        plat.forward_kinematics(l, **kw)
    assert str(compiled_error.value) == str(numpy_error.value)


def test_out_of_stroke_is_a_workspace_error(platform):
    l = platform.mid_stroke_lengths.copy()
    l[4] = platform.stroke[4, 0] - 1e-9
    status, _, info = fk_native.solve_status(platform, l)
    assert status == fk_native.STATUS["WORKSPACE"] and info[2] == 4
    _same_error(platform, l, WorkspaceError)
    l[4] = platform.stroke[4, 0] - 1e-13          # inside the 1e-12 m slack of both paths
    assert fk_native.solve_status(platform, l)[0] == fk_native.STATUS["OK"]


def test_singular_start_and_near_singular_start(platform):
    q0 = platform.home_pose.copy()
    for z, status in ((0.0, "SINGULAR"), (1e-6, "SINGULAR"), (2e-6, "OK")):  # cond inf, 1.14e6, 5.7e5
        q0[2] = z
        assert fk_native.solve_status(platform, platform.mid_stroke_lengths, q0)[0] == fk_native.STATUS[status]
    q0[2] = 1e-6
    _same_error(platform, platform.mid_stroke_lengths, SingularityError, q0=q0)


def test_singularity_rule_is_the_numpy_rule_at_every_iterate(platform, monkeypatch):
    """With the threshold inside the workspace's cond range (2.6-3.2) the C solver
    reports SINGULAR for exactly the poses the numpy solver raises for."""
    monkeypatch.setitem(defaults, "kinematics.singular_condition", 2.9)
    l = platform.inverse_kinematics(random_poses(platform, 40, seed=12))
    singular = []
    for li in l:
        try:
            kin.forward_kinematics(platform, li)
            singular.append(False)
        except SingularityError:
            singular.append(True)
    assert 5 < sum(singular) < 35
    got = [fk_native.solve_status(platform, li)[0] == fk_native.STATUS["SINGULAR"] for li in l]
    assert got == singular


def test_c_condition_number_matches_lapack():
    """The one-sided Jacobi SVD of the C solver against numpy's (LAPACK) cond_2."""
    cond = fk_native.solver()._dll.stewart_fk_condition
    cond.restype, cond.argtypes = ctypes.c_double, [ctypes.c_void_p]
    rng = np.random.default_rng(5)
    for target in (1.0, 3.0, 1e3, 1e6, 1e9):
        U, _, Vt = np.linalg.svd(rng.normal(size=(6, 6)))
        J = np.asfortranarray((U * np.geomspace(1.0, 1.0 / target, 6)) @ Vt)
        assert cond(J.ctypes.data) == pytest.approx(np.linalg.cond(J), rel=1e-6)


def test_not_converging_and_bad_input(platform):
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=9)[0])
    assert fk_native.solve_status(platform, l, max_iterations=1)[0] == fk_native.STATUS["NOT_CONVERGED"]
    _same_error(platform, l, ForwardKinematicsError, max_iterations=1)
    bad = l.copy()
    bad[1] = np.nan
    _same_error(platform, bad, InputError)
    _same_error(platform, l[:5], InputError)


def test_threads_share_the_library(platform):
    poses = random_poses(platform, 200, seed=33)
    l = platform.inverse_kinematics(poses)
    out = np.zeros_like(poses)

    def work(rows):
        for k in rows:
            out[k] = platform.forward_kinematics(l[k])

    threads = [threading.Thread(target=work, args=(range(k, 200, 4),)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_allclose(out, poses, rtol=0, atol=1e-10)


def test_second_load_does_not_recompile(platform, tmp_path, monkeypatch):
    monkeypatch.setenv("STEWART_DYN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(fk_native, "_SOLVER", [])
    builds = []
    real = fk_native.run_compiler
    monkeypatch.setattr(fk_native, "run_compiler", lambda cmd, what: builds.append(cmd) or real(cmd, what))
    l = platform.inverse_kinematics(random_poses(platform, 1, seed=34)[0])
    first = platform.forward_kinematics(l)
    lib = fk_native.solver().path
    assert len(builds) == 1 and lib.parent == tmp_path / "cache"
    stamp = lib.stat().st_mtime_ns
    monkeypatch.setattr(fk_native, "_SOLVER", [])        # as a new process would: load again
    np.testing.assert_array_equal(platform.forward_kinematics(l), first)
    assert len(builds) == 1 and fk_native.solver().path == lib and lib.stat().st_mtime_ns == stamp


MAIN_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "stewart_fk.h"
int main(int argc, char** argv) {
  double l[6], q[6];
  int j, status;
  if (argc != 7) return 64;
  for (j = 0; j < 6; ++j) l[j] = strtod(argv[j + 1], NULL);
  status = stewart_fk(l, q);
  printf("%d", status);
  for (j = 0; j < 6; ++j) printf(" %.17g", q[j]);
  printf("\n");
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
def test_standalone_c_program_matches_pinocchio(platform, tmp_path):
    c_file, h_file = fk_native.write_c(platform, tmp_path)
    assert h_file.read_text().count("int stewart_fk(const double* l, double* q);") == 1
    (tmp_path / "main.c").write_text(MAIN_C)
    exe = tmp_path / "fk_main"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
                    "-Wno-unused-variable", f"-I{tmp_path}", str(tmp_path / "main.c"), str(c_file),
                    "-o", str(exe), "-lm"], check=True, capture_output=True, text=True)
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    for q_true in random_poses(platform, 5, seed=35):
        l = platform.inverse_kinematics(q_true)
        out = subprocess.run([str(exe), *(f"{x:.17g}" for x in l)], capture_output=True, text=True,
                             check=True, env=env).stdout.split()
        assert out[0] == "0"
        np.testing.assert_allclose(np.array(out[1:], dtype=float), pinocchio_fk(platform, l),
                                   rtol=0, atol=1e-10)
    l = platform.mid_stroke_lengths.copy()
    l[0] = platform.stroke[0, 1] + 0.01
    out = subprocess.run([str(exe), *(f"{x:.17g}" for x in l)], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    assert out[0] == str(fk_native.STATUS["WORKSPACE"])
