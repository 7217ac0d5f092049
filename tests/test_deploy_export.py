"""The exported C project: it builds with make (libc/libm only), its generated step equals the
Python controller's step, its parameter vector and reference are the design's exactly."""

from __future__ import annotations

import re
import subprocess

import numpy as np
import pytest

from deploy_support import built_controller, need_compiler, short_design
from stewart_dyn.control.codegen import CompiledController, compile_shared
from stewart_dyn.deploy.export import SafetyLimits, export_controller
from stewart_dyn.core.exceptions import InputError


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export")
    design = short_design(tmp)
    return design, built_controller(tmp, design)


def test_builds_with_libc_and_libm_only(project):
    _, exe = project
    assert exe.is_file()
    libs = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    names = {re.sub(r"\.so.*", "", line.split()[0]) for line in libs.splitlines() if ".so" in line}
    assert names <= {"linux-vdso", "libc", "libm", "/lib64/ld-linux-x86-64", "/lib/ld-linux-aarch64"}, names


def test_c_step_equals_python_step(project):
    design, exe = project
    ctrl = design.controller
    lib = compile_shared(exe.parent / "smcspo.c", exe.parent / "step.so")
    c = CompiledController(ctrl, lib)
    rng = np.random.default_rng(3)
    r = design.reference.stacked()[0]
    y = design.reference.position[0, 0] + rng.normal(0, 1e-3, 6)
    x = c.init(y, r[0], ctrl.params)[0]
    np.testing.assert_allclose(x, np.asarray(ctrl.init(y, r[0], ctrl.params)).ravel(), rtol=0, atol=1e-15)
    for k in range(0, len(r), 7):                  # states along a path, inputs off the reference
        y = r[k, :6] + rng.normal(0, 2e-3, 6)
        x_c, u_c, d_c = c.step(x, y, r[k], ctrl.params)
        x_p, u_p, d_p = (np.asarray(v).ravel() for v in ctrl.step(x, y, r[k], ctrl.params))
        for a, b in ((x_c, x_p), (u_c, u_p), (d_c, d_p)):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
        assert np.abs(u_c).max() > 0          # the step does something
        x = x_c


def test_config_and_reference_are_the_design_exactly(project):
    design, exe = project
    header = (exe.parent / "deploy_config.h").read_text()
    params = re.search(r"#define SD_PARAMS \{(.*)\}", header).group(1)
    np.testing.assert_array_equal(np.array([float(v) for v in params.split(",")]), design.controller.params)
    assert f"#define SD_U_MAX {design.gains.u_max:.17g}" in header
    rows = np.loadtxt(exe.parent / "reference.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(rows, design.reference.stacked()[0])
    readme = (exe.parent / "README.md").read_text()
    assert "crc32" in readme and "$" not in readme          # the packet table, every field filled in


def test_bad_export_inputs(tmp_path, project):
    design, _ = project
    with pytest.raises(InputError, match="rate_limit"):
        SafetyLimits(rate_limit=0.0)
    with pytest.raises(InputError, match="watchdog"):
        SafetyLimits(watchdog=0)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        export_controller(design, blocker)


def test_controller_rejects_bad_options(project):
    need_compiler()
    _, exe = project
    for args, word in ((["--rig", "localhost:1"], "IPv4"), (["--rig", "127.0.0.1:70000"], "65535"),
                       (["--watchdog", "0"], "--watchdog"), (["--phase", "1.5"], "--phase"),
                       (["--reference", "/nonexistent.csv"], "--reference"), (["--frobnicate", "1"], "unknown")):
        proc = subprocess.run([str(exe), *args, "--no-realtime"], capture_output=True, text=True, timeout=10)
        assert proc.returncode == 2 and word in proc.stderr, (args, proc.stderr)


def test_generated_c_uses_only_standard_headers(project):
    _, exe = project
    includes = set()
    for name in ("main.c", "protocol.c", "protocol.h", "smcspo.c", "deploy_config.h"):
        includes |= set(re.findall(r"#include <([^>]+)>", (exe.parent / name).read_text()))
    posix = {"arpa/inet.h", "netinet/in.h", "poll.h", "sched.h", "sys/mman.h", "sys/socket.h", "unistd.h"}
    c99 = {"errno.h", "math.h", "signal.h", "stdio.h", "stdlib.h", "string.h", "time.h", "stdint.h", "stddef.h"}
    assert includes <= posix | c99, includes - posix - c99
