"""Shared pieces of the deploy tests: a short scenario, the exported and built controller,
a rig served from a thread, the controller run as a process."""

from __future__ import annotations

import json
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

from stewart_dyn.deploy import Rig, RigPlant, build_project, deployed_design, export_controller, open_socket
from stewart_dyn.deploy.export import SafetyLimits

#: 0.3 s hold + 0.5 s of Fig. 6 motion: 81 periods, under a second of wall clock.
SHORT = "[reference]\nhold = 0.3\nduration = 0.5\n"


def need_compiler() -> None:
    if shutil.which("make") is None or (shutil.which("gcc") or shutil.which("cc")) is None:
        pytest.skip("no make or C compiler (gcc/cc) on PATH: the exported C project cannot be built")


def short_design(tmp: Path):
    scenario = tmp / "short.toml"
    scenario.write_text(SHORT, encoding="ascii")
    return deployed_design(scenario)


def built_controller(tmp: Path, design, limits: SafetyLimits = SafetyLimits()) -> Path:
    need_compiler()
    return build_project(export_controller(design, tmp / "controller", limits))


class RigThread:
    """A rig serving one session from a thread on an ephemeral 127.0.0.1 port."""

    def __init__(self, design, rig_class=Rig, port: int = 0, **kw) -> None:
        self.sock = open_socket("127.0.0.1", port)
        self.port = self.sock.getsockname()[1]
        self.rig = rig_class(RigPlant(design.platform, design.plant, design.reference, seed=1), **kw)
        self.summary: dict = {}
        self.thread = threading.Thread(target=self._serve, daemon=True)

    def _serve(self) -> None:
        self.summary = self.rig.serve(self.sock, start_timeout=30.0)
        self.sock.close()

    def start(self) -> "RigThread":
        self.thread.start()
        return self

    def join(self, timeout: float = 30.0) -> dict:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the rig did not finish"
        return self.summary


def run_controller(exe: Path, port: int, *args: str, timeout: float = 60.0) -> tuple[int, dict, str]:
    """Run the controller against 127.0.0.1:port; (exit status, its JSON summary, stderr)."""
    proc = subprocess.run([str(exe), "--rig", f"127.0.0.1:{port}", "--no-realtime",
                           "--reference", str(exe.parent / "reference.csv"), "--log", str(exe.parent / "log.csv"),
                           *args], capture_output=True, text=True, timeout=timeout)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    return proc.returncode, (json.loads(lines[-1]) if lines else {}), proc.stderr


def start_controller(exe: Path, port: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(exe), "--rig", f"127.0.0.1:{port}", "--no-realtime",
                             "--reference", str(exe.parent / "reference.csv"), "--log", str(exe.parent / "log.csv"),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
