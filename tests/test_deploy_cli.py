"""``stewart-dyn export-controller`` and ``stewart-dyn rig``: bad values are one clear error
line and exit status 2; the export writes the project; the rig serves a session."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from deploy_support import SHORT
from stewart_dyn.cli import main
from stewart_dyn.deploy import protocol as pr
from stewart_dyn.deploy.arguments import address


@pytest.mark.parametrize("argv, message", [
    (["rig", "--listen", "nowhere"], "invalid address 'nowhere'"),
    (["rig", "--listen", "127.0.0.1:70000"], "the port must be in [0, 65535]"),
    (["rig", "--duration", "-1"], "invalid duration -1.0"),
    (["rig", "--mode", "fast"], "invalid choice: 'fast'"),
    (["rig", "--timeout", "nan"], "invalid duration nan"),
    (["export-controller"], "the following arguments are required: --out"),
])
def test_argument_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.parametrize("extra, message", [
    (["--identification", "/nonexistent/identification.toml"], "'/nonexistent/identification.toml' does not exist"),
    (["--tuning", "/nonexistent/tuning.toml"], "does not exist"),
    (["--rate-limit", "0"], "rate_limit must be a finite number > 0 V/s, got 0.0"),
    (["--watchdog", "0"], "watchdog must be an integer in [1, 100000] periods, got 0"),
])
def test_export_value_errors(extra, message, tmp_path, capsys):
    assert main(["export-controller", "--out", str(tmp_path / "c"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stewart-dyn export-controller: error: ") and message in err


def test_rig_value_errors(capsys):
    assert main(["rig", "--seed", "-3"]) == 2
    assert "--seed must be an integer >= 0, got -3" in capsys.readouterr().err
    assert main(["rig", "--listen", "192.0.2.1:1"]) == 2          # not an address of this machine
    assert "cannot listen on 192.0.2.1:1" in capsys.readouterr().err


def test_export_writes_the_project(tmp_path, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    assert main(["export-controller", "--out", str(tmp_path / "c"), "--scenario", str(scenario)]) == 0
    assert "81 reference periods" in capsys.readouterr().out
    assert {p.name for p in (tmp_path / "c").iterdir()} >= {"main.c", "protocol.c", "protocol.h", "Makefile",
                                                           "smcspo.c", "smcspo.h", "deploy_config.h",
                                                           "reference.csv", "README.md"}


def test_address_default_is_loopback():
    assert address("127.0.0.1:47000") == ("127.0.0.1", 47000)


def test_rig_command_serves_a_session(tmp_path, capsys):
    """The rig sub-command on an ephemeral port, a controller stand-in saying HELLO then BYE."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    out: dict = {}
    thread = threading.Thread(target=lambda: out.update(code=main(
        ["rig", "--listen", "127.0.0.1:0", "--scenario", str(scenario), "--record", str(tmp_path / "r.npz")])))
    thread.start()
    port = None
    for _ in range(600):
        text = capsys.readouterr().out
        if "rig listening on 127.0.0.1:" in text:
            port = int(text.split("rig listening on 127.0.0.1:")[1].split()[0])
            break
        time.sleep(0.05)
    assert port is not None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(pr.pack(pr.Packet(pr.HELLO, 1)), ("127.0.0.1", port))
        s.settimeout(10)
        first = pr.Receiver((pr.READING,)).accept(s.recv(512))
        assert first.flags & pr.INITIAL and first.flags & pr.LOCKSTEP
        s.sendto(pr.pack(pr.Packet(pr.BYE, 2)), ("127.0.0.1", port))
    thread.join(30)
    assert out["code"] == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["outcome"] == "controller finished" and (tmp_path / "r.npz").is_file()
