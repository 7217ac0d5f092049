"""Network exposure of the live viewer: its meshcat server listens on 127.0.0.1 only unless
``--host`` says otherwise, its zmq command socket always stays local, and it is stopped."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from urllib.parse import urlparse

import psutil
import pytest

from stewart_dyn.cli import main as cli_main
from stewart_dyn.core.exceptions import ConfigurationError
from stewart_dyn.viz import stop_server, view
from stewart_dyn.viz.server import is_loopback, start_server, stop


def listening(pid: int) -> set[tuple[str, int]]:
    """(ip, port) of every listening TCP socket of process ``pid``."""
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN}


def servers_of_this_process() -> list[psutil.Process]:
    return [p for p in psutil.Process().children(recursive=True)
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE
            and "stewart_dyn.viz.server" in " ".join(p.cmdline())]


def refused(host: str, port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex((host, port)) != 0


@pytest.fixture
def started():
    procs = []
    yield procs
    for proc in procs:
        stop(proc)
    assert all(p.poll() is not None for p in procs)


def test_the_viewer_listens_on_localhost_only_and_stops(platform, started):
    vis = view(platform)
    proc = vis.window.server_proc
    started.append(proc)
    web, zmq = urlparse(vis.url()), urlparse(vis.window.zmq_url)
    sockets = listening(proc.pid)
    assert sockets == {("127.0.0.1", web.port), ("127.0.0.1", zmq.port)}
    with urllib.request.urlopen(vis.url(), timeout=5) as page:          # and it serves the page
        assert page.status == 200 and b"meshcat" in page.read().lower()
    stop_server(vis)
    assert proc.poll() is not None and not psutil.pid_exists(proc.pid)
    assert refused("127.0.0.1", web.port) and refused("127.0.0.1", zmq.port)


def test_host_moves_only_the_web_server(started):
    proc, zmq_url, web_url = start_server("127.0.0.2")     # another loopback address: not exposed
    started.append(proc)
    web, zmq = urlparse(web_url), urlparse(zmq_url)
    assert web.hostname == "127.0.0.2" and zmq.hostname == "127.0.0.1"
    assert listening(proc.pid) == {("127.0.0.2", web.port), ("127.0.0.1", zmq.port)}
    with urllib.request.urlopen(web_url, timeout=5) as page:
        assert page.status == 200


@pytest.mark.parametrize("host, reason", [("no such host!", "Name or service not known|not known"),
                                          ("192.0.2.1", "Cannot assign requested address")])
def test_a_host_that_cannot_be_listened_on_is_a_clear_error(host, reason):
    before = len(servers_of_this_process())
    with pytest.raises(ConfigurationError, match=rf"viewer host '{host}' cannot be listened on: ({reason})"):
        start_server(host)
    assert len(servers_of_this_process()) == before


def test_loopback_detection():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("127.0.0.2")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("no such host!")


def test_view_command_serves_on_localhost_and_stops(capsys):
    assert cli_main(["view", "--seconds", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "meshcat viewer: http://127.0.0.1:" in out and "warning" not in out
    assert servers_of_this_process() == []
    assert cli_main(["view", "--host", "192.0.2.1", "--seconds", "0.1"]) == 2
    assert "stewart-dyn view: error: viewer host '192.0.2.1' cannot be listened on" in capsys.readouterr().err


def test_view_help_documents_host(capsys):
    with pytest.raises(SystemExit):
        cli_main(["view", "--help"])
    assert "--host" in capsys.readouterr().out


def test_sigterm_on_the_view_command_stops_its_server_child(tmp_path):
    """SIGTERM (what a service manager or ``kill`` sends) ends ``stewart-dyn view`` and its
    meshcat server child (started in its own session, so the signal does not reach it): the
    child's process is gone and its ports refuse connections."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from stewart_dyn.cli import main; "
                             "sys.exit(main(['view', '--seconds', '120']))"],
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        line = ""
        while "serving" not in line:
            line = proc.stdout.readline()
            assert line, "the viewer exited before serving"
        (child,) = [p for p in psutil.Process(proc.pid).children()
                    if "stewart_dyn.viz.server" in " ".join(p.cmdline())]
        ports = {port for _, port in listening(child.pid)}
        assert ports, "the server child listens on no port"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 128 + signal.SIGTERM
        deadline = time.monotonic() + 10
        while child.is_running() and child.status() != psutil.STATUS_ZOMBIE and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not child.is_running() or child.status() == psutil.STATUS_ZOMBIE
        assert all(refused("127.0.0.1", port) for port in ports)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
