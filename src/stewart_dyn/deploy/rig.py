r"""``stewart-dyn rig``: the experiment plant as a soft-real-time simulated rig on UDP.

The rig waits for a controller's HELLO (:mod:`~stewart_dyn.deploy.protocol`), answers with
the initial reading (flag INITIAL: the noise-free reading at rest, the offline loop's
:math:`y_0`), then serves readings and applies commands in one of two modes:

``lockstep`` (default)
    The rig advances the plant one controller period per valid command answering its latest
    reading: reading :math:`y_k`, command :math:`u_k`, plant over :math:`[kT, (k+1)T)` with
    the command in flight of the plant's loop delay (:meth:`RigPlant.advance`), reading
    :math:`y_{k+1}`, ... The simulated time waits for the controller, so the trajectory is
    the offline closed loop's whatever the timing: with the same commands and noise the
    leg lengths agree bit for bit; a controller tick without a fresh reading only delays it
    (commands more than a period apart count as ``late_periods``). A reading or command lost
    on the way stalls the loop: after :data:`RESEND_PERIODS` periods without a command the
    rig sends its reading again, and the controller answers a repeated reading with its
    command again.
``wallclock``
    The rig keeps its own 100 Hz clock (absolute deadlines, ``time.monotonic_ns``): at tick
    :math:`k` it sends :math:`y_k`, then advances the plant with the newest command that
    answered :math:`y_{k-1}`; the one period of command delay of the plant
    (``LoopDelay("command", 1)``, the only delay this mode simulates) is the real budget
    for transport and computation. A command that has not arrived by the tick is missing:
    the previous one is held (``missing_commands``) and the trajectory departs from the
    offline one. A tick whose work ends after the next tick is a late period.

Counters: late periods, missing and stale commands (answering an older reading), rejected
datagrams by reason (:class:`~stewart_dyn.deploy.protocol.Counters`), the reading-to-command
time on the rig's clock and the command's transit (the controller's send time to the rig's
receive time: one clock on one host). The run ends on the controller's BYE, after
``duration`` s of simulated time, after ``timeout`` s without a command, or when the plant
leaves its stroke. ``view`` shows the pose in meshcat at up to 25 frames per second.
:func:`go_realtime` asks for ``SCHED_FIFO`` (below the controller's priority) where
permitted: on a loaded machine a time-shared Python rig misses its 10 ms ticks.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.exceptions import ConfigurationError, InputError
from ..sim.loop_delay import LoopDelay
from . import protocol as pr
from .arguments import MODES
from .rig_plant import RigPlant

#: The initial reading's sequence number; reading :math:`y_k` has ``INITIAL_SEQ + 1 + k``.
INITIAL_SEQ = 1
#: Lock-step: periods without a command after which the rig sends its reading again (lost
#: reading or command; the controller answers a repeated reading with its command again).
RESEND_PERIODS = 3
#: Frames per second of the live meshcat view.
VIEW_FPS = 25.0


#: The rig's SCHED_FIFO priority where permitted: below the controller's (half the maximum).
RIG_PRIORITY = 40


def go_realtime() -> str:
    """Ask for ``SCHED_FIFO`` at :data:`RIG_PRIORITY` (the rig's periods on time under load);
    returns what was granted, for the rig's start line."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RIG_PRIORITY))
    except (OSError, AttributeError) as exc:
        return f"SCHED_FIFO not permitted ({exc}): running SCHED_OTHER"
    return f"SCHED_FIFO priority {RIG_PRIORITY}"


def open_socket(host: str, port: int) -> socket.socket:
    """A UDP socket bound to ``host:port`` (port 0: an ephemeral one); an InputError naming
    the address when it cannot be bound."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except (OSError, OverflowError) as exc:
        sock.close()
        raise InputError(f"cannot listen on {host}:{port}: {exc}") from None
    return sock


@dataclass
class RigRecord:
    """What the rig did, per simulated period ``k``: the reading sent ``y`` (m), the true leg
    lengths ``l`` (m) at the tick, the command that acted over the period ``u`` (V), ``held``:
    no fresh command had arrived for it (wall clock: the previous one acted); and the
    timing samples (ns) of every accepted command."""

    y: list[np.ndarray] = field(default_factory=list)
    l: list[np.ndarray] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    held: list[bool] = field(default_factory=list)
    reply_ns: list[int] = field(default_factory=list)
    transit_ns: list[int] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)


def _percentiles(values: list[int]) -> dict[str, float]:
    if not values:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    a = np.asarray(values, dtype=float) / 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


class Rig:
    """The simulated rig serving one controller session (module docstring).

    Parameters
    ----------
    plant : RigPlant
    mode : {"lockstep", "wallclock"}
    duration : float, optional
        Simulated seconds after which the rig stops (``None``: until BYE or ``timeout``).
    timeout : float
        Seconds without a command (after the start) that end the session.
    view : bool
        Live meshcat view (needs the ``viz`` extra).
    """

    def __init__(self, plant: RigPlant, *, mode: str = "lockstep", duration: float | None = None,
                 timeout: float = 2.0, view: bool = False) -> None:
        if mode not in MODES:
            raise InputError(f"rig mode must be one of {list(MODES)}, got {mode!r}")
        if mode == "wallclock" and plant.config.delay != LoopDelay("command", 1, 0.0):
            raise ConfigurationError(f"the wall-clock rig simulates one period of command delay (the transport), "
                                     f"got the plant's delay {plant.config.delay.describe()!r}: use mode 'lockstep'")
        if duration is not None and not (np.isfinite(duration) and duration > 0):
            raise InputError(f"rig duration must be a number > 0 s, got {duration!r}")
        if not (np.isfinite(timeout) and timeout > 0):
            raise InputError(f"rig timeout must be a number > 0 s, got {timeout!r}")
        self.plant, self.mode, self.duration, self.timeout = plant, mode, duration, float(timeout)
        self.dt_ns = int(round(plant.config.control_dt * 1e9))
        self.rx = pr.Receiver((pr.HELLO, pr.COMMAND, pr.BYE))
        self.record = RigRecord()
        self.peer: Any = None
        self.seq = INITIAL_SEQ
        self.late_periods = self.missing_commands = self.stale_commands = self.resent_readings = 0
        self._sent: list[bytes] = []             # the last datagrams sent (initial, y_0: a restart)
        self.outcome = "not started"
        self._view = _LiveView(plant) if view else None

    # -- sending and receiving ----------------------------------------------------------
    def _send_reading(self, sock: socket.socket, y: np.ndarray, ack: int, flags: int = 0) -> None:
        flags |= pr.LOCKSTEP if self.mode == "lockstep" else 0
        data = pr.pack(pr.Packet(pr.READING, self.seq, tuple(y), flags=flags, ack=ack,
                                 t_send_ns=time.monotonic_ns()))
        self._sent.append(data)
        del self._sent[:-2]
        self._transmit(sock, data)

    def _transmit(self, sock: socket.socket, data: bytes) -> None:
        """Send one datagram to the controller (a test replaces it to inject faults)."""
        sock.sendto(data, self.peer)

    def _receive(self, sock: socket.socket, timeout: float | None) -> pr.Packet | None:
        """The next valid packet from the peer within ``timeout`` s (``None``: none)."""
        sock.settimeout(timeout)
        try:
            data, addr = sock.recvfrom(512)
        except (socket.timeout, BlockingIOError):
            return None
        if self.peer is not None and addr != self.peer:
            self.rx.counters.foreign += 1
            return None
        if self.peer is not None:
            return self.rx.accept(data)
        # no session yet: only a HELLO starts one, and nothing else may move the sequence
        packet = pr.Receiver(self.rx.expect, self.rx.counters).accept(data)
        if packet is not None and packet.kind != pr.HELLO:
            self.rx.counters.accepted -= 1
            self.rx.counters.foreign += 1
            return None
        if packet is not None:
            self.peer = addr
        return packet

    def _drain(self, sock: socket.socket) -> None:
        while self._receive(sock, 0.0) is not None:
            pass

    def _accept_command(self, p: pr.Packet, now: int) -> None:
        self.record.reply_ns.append(now - p.t_echo_ns)
        self.record.transit_ns.append(now - p.t_send_ns)

    # -- the session ----------------------------------------------------------------------
    def serve(self, sock: socket.socket, start_timeout: float | None = None) -> dict:
        """Wait for a HELLO (up to ``start_timeout`` s; ``None``: for ever), run the session,
        return :meth:`summary`."""
        deadline = None if start_timeout is None else time.monotonic() + start_timeout
        while self.peer is None:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                self.outcome = "no controller"
                return self.summary()
            self._receive(sock, left)
        self._drain(sock)                        # HELLOs queued while the rig was not serving
        self._send_reading(sock, self.plant.initial_reading(), 0, pr.INITIAL)
        try:
            (self._lockstep if self.mode == "lockstep" else self._wallclock)(sock)
        except KeyboardInterrupt:
            self.outcome = "interrupted"
        return self.summary()

    def _reading(self, sock: socket.socket, ack: int) -> None:
        y, l = self.plant.reading()
        self.seq += 1
        self.record.y.append(y)
        self.record.l.append(l)
        self._send_reading(sock, y, ack)

    def _finished(self) -> bool:
        if self.plant.failed:
            self.outcome = self.plant.failed
        elif self.duration is not None and self.plant.k * self.plant.config.control_dt >= self.duration - 1e-9:
            self.outcome = "duration reached"
        else:
            if self._view is not None:
                self._view.show(self.plant.pose())
            return False
        return True

    def _lockstep(self, sock: socket.socket) -> None:
        self._reading(sock, 0)
        last = sent = time.monotonic_ns()
        while True:
            p = self._receive(sock, RESEND_PERIODS * self.dt_ns / 1e9)
            now = time.monotonic_ns()
            if p is None:
                if now - last >= self.timeout * 1e9:
                    self.outcome = f"no command for {self.timeout:g} s"
                    return
                if now - sent >= RESEND_PERIODS * self.dt_ns:   # reading or command lost: again
                    self._transmit(sock, self._sent[-1])
                    self.resent_readings, sent = self.resent_readings + 1, now
                continue
            if p.kind == pr.BYE:
                self.outcome = "controller finished"
                return
            if p.kind == pr.HELLO and not self.record.u:        # the initial reading was lost
                for data in self._sent:
                    self._transmit(sock, data)
                continue
            if p.kind != pr.COMMAND or p.ack != self.seq:
                self.stale_commands += p.kind == pr.COMMAND
                continue
            gap = round((now - last) / self.dt_ns)
            if self.record.u and gap > 1:        # more than a period since the last command
                self.late_periods += 1
                self.missing_commands += gap - 1
            last = now
            self._accept_command(p, now)
            self.record.u.append(self.plant.advance(np.array(p.values)))
            self.record.held.append(False)
            if self._finished():
                return
            self._reading(sock, p.seq)
            sent = time.monotonic_ns()

    def _wallclock(self, sock: socket.socket) -> None:
        tick = time.monotonic_ns() + self.dt_ns
        u, fresh, last_command = np.zeros(6), False, time.monotonic_ns()
        while True:
            while (left := tick - time.monotonic_ns()) > 0:
                p = self._receive(sock, left / 1e9)
                if p is None:
                    continue
                if p.kind == pr.BYE:
                    self.outcome = "controller finished"
                    return
                if p.kind == pr.COMMAND:          # the newest command acts next
                    last_command = time.monotonic_ns()
                    self._accept_command(p, last_command)
                    u, fresh = np.array(p.values), fresh or p.ack == self.seq
                    self.stale_commands += p.ack != self.seq
            held = bool(self.record.y) and not fresh
            self.missing_commands += held
            self.record.held.append(held)
            fresh = False
            self._reading(sock, self.rx.last_seq or 0)
            self.record.u.append(self.plant.advance_with(u))
            if self._finished():
                return
            if time.monotonic_ns() - last_command > self.timeout * 1e9:
                self.outcome = f"no command for {self.timeout:g} s"
                return
            tick += self.dt_ns
            if time.monotonic_ns() > tick:
                self.late_periods += 1

    def summary(self) -> dict:
        """Counts and timing of the session (JSON-ready)."""
        return {"outcome": self.outcome, "mode": self.mode, "periods": self.plant.k,
                "late_periods": self.late_periods, "missing_commands": self.missing_commands,
                "stale_commands": self.stale_commands, "resent_readings": self.resent_readings,
                "packets": self.rx.counters.as_dict(),
                "reply_us": _percentiles(self.record.reply_ns), "transit_us": _percentiles(self.record.transit_ns)}

    def save(self, path: str | Path) -> Path:
        """The record (:class:`RigRecord`) and :meth:`summary` as ``.npz``."""
        path = Path(path)
        n = len(self.record.u)
        rec = self.record
        np.savez(path, y=np.array(rec.y[:n]).reshape(-1, 6), l=np.array(rec.l[:n]).reshape(-1, 6),
                 u=np.array(rec.u).reshape(-1, 6), held=np.array(rec.held, dtype=bool),
                 reply_ns=np.array(rec.reply_ns, dtype=np.int64),
                 transit_ns=np.array(rec.transit_ns, dtype=np.int64), summary=json.dumps(self.summary()))
        return path


class _LiveView:
    """The pose in a meshcat viewer, drawn by a thread at most :data:`VIEW_FPS` times per
    second (the rig's loop only leaves the newest pose)."""

    def __init__(self, plant: RigPlant) -> None:
        from ..viz.scene import PlatformScene  # optional: the viewer needs meshcat ([viz])
        from ..viz.viewer import view  # optional: the viewer needs meshcat ([viz])
        self.vis = view(plant.platform, plant.pose())
        self.scene = PlatformScene(plant.platform)
        self.pose: np.ndarray | None = None
        threading.Thread(target=self._draw, daemon=True).start()

    def show(self, q: np.ndarray) -> None:
        self.pose = q

    def _draw(self) -> None:
        while True:
            q, self.pose = self.pose, None
            if q is not None:
                self.scene.set_pose(self.vis, q)
            time.sleep(1.0 / VIEW_FPS)
