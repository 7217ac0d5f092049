"""The built C controller against the simulated rig on 127.0.0.1 (short runs, ephemeral ports):
lock-step agreement with the offline closed loop bit for bit, faulty packets rejected and
counted while the loop holds, a controller started before the rig waits, a rig that stops
trips the watchdog (commands ramped to zero, non-zero exit), the wall-clock rig."""

from __future__ import annotations

import socket
import time
import zlib

import numpy as np
import pytest

from deploy_support import RigThread, built_controller, run_controller, short_design, start_controller
from stewart_dyn.deploy import protocol as pr
from stewart_dyn.deploy.rehearsal import agreement, commands_by_period, offline_run, read_log
from stewart_dyn.deploy.rig import Rig, open_socket


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loop")
    design = short_design(tmp)
    return design, built_controller(tmp, design), offline_run(design, seed=1)


def _agreement(rig: Rig, exe, offline):
    u = commands_by_period(read_log(exe.parent / "log.csv"), offline.y.shape[1])
    return agreement(offline, np.array(rig.record.y), np.array(rig.record.l), u)


def test_lockstep_run_is_the_offline_loop_bit_for_bit(setup):
    design, exe, offline = setup
    rig = RigThread(design).start()
    code, summary, err = run_controller(exe, rig.port)
    served = rig.join()
    assert code == 0, err
    assert summary["outcome"] == "finished" and summary["packets"]["rejected"] == 0
    assert served["outcome"] == "controller finished" and served["packets"]["rejected"] == 0
    agree = _agreement(rig.rig, exe, offline)
    assert agree.periods == design.reference.n_samples and agree.bitwise, agree
    assert np.ptp(offline.l[0], axis=0).max() > 5e-3        # the legs did move
    _logged_pose_is_the_forward_kinematics_of_the_reading(design, read_log(exe.parent / "log.csv"))


def _logged_pose_is_the_forward_kinematics_of_the_reading(design, log):
    """The loop's compiled C forward kinematics (stewart_fk.c) against Platform's of the
    same readings, on every third fresh row."""
    fresh = np.flatnonzero(log["fresh"] == 1)[::3]
    assert fresh.size > 10 and np.all(log["fk_status"][fresh] == 0)
    pose = np.stack([log[k] for k in ("x_m", "y_m", "z_m", "alpha_rad", "beta_rad", "gamma_rad")], axis=1)
    for k in fresh:
        q = design.platform.forward_kinematics(log["y"][k], q0=pose[k - 1] if k else None)
        np.testing.assert_allclose(pose[k], q, atol=1e-10)
    assert np.ptp(pose[fresh, 2]) > 1e-3                      # the platform heaved


class FaultyRig(Rig):
    """Sends, around chosen readings, a duplicate, an older reading, a truncated, a corrupted,
    a wrong-magic, a wrong-version, a wrong-kind and a NaN datagram, and drops one reading."""

    def _transmit(self, sock: socket.socket, data: bytes) -> None:
        seq = int.from_bytes(data[12:16], "little")
        if seq == 20 and not getattr(self, "dropped", False):
            self.dropped = True                  # lost: the rig sends it again after 3 periods
            return
        sock.sendto(data, self.peer)
        bad = {10: data, 11: self._sent[0] if len(self._sent) > 1 else data, 12: data[:50], 13: _flip(data, 50),
               14: _flip(data, 1), 15: _recrc(_set(data, 4, b"\x02\x00")), 16: _recrc(_set(data, 6, b"\x03\x00")),
               17: _recrc(_set(data, 36, np.array([np.nan]).tobytes()))}
        if seq in bad:
            sock.sendto(bad[seq], self.peer)


def _set(data: bytes, at: int, part: bytes) -> bytes:
    return data[:at] + part + data[at + len(part):]


def _flip(data: bytes, at: int) -> bytes:
    return _set(data, at, bytes([data[at] ^ 0x10]))


def _recrc(data: bytes) -> bytes:
    return data[:84] + zlib.crc32(data[:84]).to_bytes(4, "little")


def test_faulty_packets_are_rejected_and_counted_while_the_loop_holds(setup):
    design, exe, offline = setup
    rig = RigThread(design, rig_class=FaultyRig).start()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as junk:   # before the session: dropped
        command = pr.pack(pr.Packet(pr.COMMAND, 5, (9.0,) * 6))
        for data in (command[:40], _flip(command, 40), command):
            junk.sendto(data, ("127.0.0.1", rig.port))
    code, summary, err = run_controller(exe, rig.port)
    served = rig.join()
    assert code == 0, err
    assert served["packets"]["bad_length"] == 1 and served["packets"]["bad_crc"] == 1
    assert served["packets"]["foreign"] >= 1          # the stray command moved no sequence
    counts = summary["packets"]
    for reason in ("bad_length", "bad_crc", "bad_magic", "bad_version", "bad_kind", "bad_value", "duplicate",
                   "reordered"):
        assert counts[reason] >= 1, (reason, counts)
    assert summary["missed_readings"] >= 2 and served["resent_readings"] >= 1   # the dropped reading
    assert _agreement(rig.rig, exe, offline).bitwise     # lock-step: the faults cost time, not accuracy


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_controller_started_before_the_rig_waits(setup):
    design, exe, offline = setup
    port = _free_port()
    proc = start_controller(exe, port)
    time.sleep(1.0)
    assert proc.poll() is None                            # still waiting, not failed
    rig = RigThread(design, port=port).start()
    out, err = proc.communicate(timeout=60)
    rig.join()
    assert proc.returncode == 0, err
    assert "waiting for the rig" in err
    assert _agreement(rig.rig, exe, offline).bitwise


def test_rig_stopping_mid_run_trips_the_watchdog(setup):
    """A stand-in rig: the initial reading and 30 readings (the reference's l_d + 2 mm, so that
    the commands are not zero), then silence.
    The controller ramps its commands to zero over --ramp periods and exits 3."""
    design, exe, _ = setup
    sock = open_socket("127.0.0.1", 0)
    proc = start_controller(exe, sock.getsockname()[1], "--watchdog", "5", "--ramp", "4")
    sock.settimeout(10.0)
    data, peer = sock.recvfrom(512)
    assert pr.Receiver((pr.HELLO,)).accept(data).kind == pr.HELLO
    l_d = design.reference.position[0] + 2e-3
    sock.sendto(pr.pack(pr.Packet(pr.READING, 1, tuple(l_d[0]), flags=pr.INITIAL)), peer)
    commands, rx = [], pr.Receiver((pr.COMMAND, pr.HELLO))
    for k in range(30):
        sock.sendto(pr.pack(pr.Packet(pr.READING, 2 + k, tuple(l_d[k]))), peer)
        while True:
            p = rx.accept(sock.recvfrom(512)[0])
            if p is not None and p.kind == pr.COMMAND:
                commands.append(p)
                break
    while True:                                           # silence: the watchdog, then the ramp
        p = rx.accept(sock.recvfrom(512)[0])
        if p is not None and p.kind == pr.COMMAND:
            commands.append(p)
            if np.all(np.array(p.values) == 0.0):
                break
    out, err = proc.communicate(timeout=10)
    sock.close()
    assert proc.returncode == 3 and "watchdog: no valid reading for 5 periods" in err
    ramp = [c for c in commands if c.flags & pr.RAMP]
    assert len(ramp) == 4 and all(not c.flags & pr.RAMP for c in commands[:30])
    u_last = np.array(commands[29].values)
    assert np.abs(u_last).max() > 0
    for i, c in enumerate(ramp, start=1):                 # linear to zero from the last command
        np.testing.assert_allclose(c.values, u_last * (4 - i) / 4, rtol=0, atol=1e-15)


def test_rig_that_stops_ends_a_real_run_in_the_watchdog(setup):
    design, exe, _ = setup
    rig = RigThread(design, duration=0.2).start()
    code, summary, err = run_controller(exe, rig.port)
    served = rig.join()
    assert served["outcome"] == "duration reached" and served["periods"] == 20
    assert code == 3 and summary["outcome"] == "watchdog" and "ramping the commands to zero" in err


def test_wallclock_rig_agrees_until_a_command_is_late(setup):
    design, exe, offline = setup
    rig = RigThread(design, mode="wallclock").start()
    code, summary, err = run_controller(exe, rig.port)
    served = rig.join()
    assert code == 0, err
    assert served["mode"] == "wallclock" and served["periods"] >= design.reference.n_samples
    agree = _agreement(rig.rig, exe, offline)
    held = np.flatnonzero(rig.rig.record.held)             # no fresh command by the rig's tick
    skipped = np.flatnonzero(np.isnan(commands_by_period(read_log(exe.parent / "log.csv"),
                                                         design.reference.n_samples)[:, 0]))
    late = min([*(held - 1), *skipped, design.reference.n_samples])
    assert agree.first == -1 or agree.first >= late, (agree, held[:5], skipped[:5])   # bit for bit until then
