"""A meshcat server whose viewer page listens on one host only (default 127.0.0.1).

meshcat 0.3.2's ``meshcat.servers.zmqserver`` binds its zmq command socket to 127.0.0.1
but starts the web server (viewer page and websocket) with ``app.listen(port)``, i.e. on
every interface (``0.0.0.0`` and ``::``), so anyone on the network can watch.
:class:`HostBridge` passes the host to ``listen``; the zmq command socket stays on
127.0.0.1 whatever the host (only this machine can change the scene).
:func:`start_server` runs it as a subprocess (``python -m stewart_dyn.viz.server``) and
returns its zmq and web addresses, for ``meshcat.Visualizer(zmq_url=...)``.
"""

from __future__ import annotations

import argparse
import atexit
import functools
import ipaddress
import queue
import socket
import subprocess
import sys
import tempfile
import threading
import time
from typing import IO

from meshcat.servers.zmqserver import ZMQWebSocketBridge

from ..core.exceptions import ConfigurationError
from .arguments import DEFAULT_HOST

#: Host of the zmq command socket (always local).
ZMQ_HOST = "127.0.0.1"


class HostBridge(ZMQWebSocketBridge):
    """meshcat's zmq/websocket bridge with the web server bound to ``host`` only."""

    def __init__(self, host: str = DEFAULT_HOST, **kwargs) -> None:
        super().__init__(host=host, **kwargs)
        if ":" in host:                                   # an IPv6 literal in a URL
            self.web_url: str = self.web_url.replace(f"//{host}:", f"//[{host}]:", 1)

    def make_app(self):
        """The tornado application, its ``listen`` bound to :attr:`host`."""
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=self.host)
        return app

    def setup_zmq(self, url: str):
        """Bind the zmq command socket on :data:`ZMQ_HOST`, not on the viewer host."""
        return super().setup_zmq(url.replace(f"//{self.host}:", f"//{ZMQ_HOST}:", 1))


def check_host(host: str) -> None:
    """Raise :class:`ConfigurationError` unless a TCP socket can be bound on ``host``."""
    try:
        family = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0][0]
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.bind((host, 0))
    except (OSError, UnicodeError) as exc:
        raise ConfigurationError(f"viewer host {host!r} cannot be listened on: "
                                 f"{getattr(exc, 'strerror', None) or exc}") from None


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address (this machine only)."""
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError):
        return False
    return all(ipaddress.ip_address(str(info[4][0]).split("%")[0]).is_loopback for info in infos)


def _forward_lines(proc: subprocess.Popen, lines: queue.Queue) -> None:
    """Put every stdout line of ``proc`` in ``lines``, then ``None`` (keeps the pipe drained)."""
    assert proc.stdout is not None                        # started with stdout=PIPE
    for raw in proc.stdout:
        lines.put(raw.decode("utf-8", "replace").strip())
    lines.put(None)


def _startup_urls(proc: subprocess.Popen, lines: queue.Queue, deadline: float,
                  stderr: IO[bytes]) -> dict[str, str]:
    """The ``zmq_url=`` and ``web_url=`` lines the server prints once it listens (``stderr``: the
    file the server's stderr goes to, quoted if it does not start)."""
    urls: dict[str, str] = {}
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            line = None
        if line is None:
            stop(proc)
            stderr.seek(0)
            raise ConfigurationError("the meshcat server did not start: "
                                     + stderr.read().decode("utf-8", "replace")[-500:])
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    return urls


def start_server(host: str = DEFAULT_HOST, timeout: float = 30.0) -> tuple[subprocess.Popen, str, str]:
    """Start a :class:`HostBridge` server in a subprocess.

    Parameters
    ----------
    host : str
        Address the viewer's web server listens on (default 127.0.0.1: this machine only).
    timeout : float
        Seconds to wait for the server to report its addresses.

    Returns
    -------
    (subprocess.Popen, str, str)
        The server process (killed at interpreter exit), its zmq URL and its web URL.

    Raises
    ------
    ConfigurationError
        ``host`` cannot be listened on, or the server did not start within ``timeout``.
    """
    check_host(host)
    stderr = tempfile.TemporaryFile()      # proc.stderr is None for a file: keep our handle
    proc = subprocess.Popen([sys.executable, "-u", "-m", __name__, "--host", host],
                            stdout=subprocess.PIPE, stderr=stderr, start_new_session=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_forward_lines, args=(proc, lines), daemon=True).start()
    urls = _startup_urls(proc, lines, time.monotonic() + timeout, stderr)
    atexit.register(stop, proc)
    return proc, urls["zmq_url"], urls["web_url"]


def stop(proc: subprocess.Popen) -> None:
    """Kill the server process ``proc`` and wait for it (nothing if it has exited)."""
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def main(argv: list[str] | None = None) -> None:
    """Serve the meshcat viewer on ``--host`` (default 127.0.0.1) until killed."""
    parser = argparse.ArgumentParser(prog="python -m stewart_dyn.viz.server", description=main.__doc__)
    parser.add_argument("--host", default=DEFAULT_HOST, help="viewer address (default 127.0.0.1)")
    args = parser.parse_args(argv)
    bridge = HostBridge(host=args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
