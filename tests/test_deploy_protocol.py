"""The controller <-> rig packet: round trip, the CRC of zlib, every fault rejected and counted,
and the C implementation (templates/protocol.c) byte for byte the same as the Python one."""

from __future__ import annotations

import ctypes
import math
import struct
import subprocess
import zlib
from importlib import resources

import pytest

from deploy_support import need_compiler
from stewart_dyn.deploy import protocol as pr


def _reading(seq: int, values=(1.1, 1.2, 1.3, 1.4, 1.5, 1.6)) -> bytes:
    return pr.pack(pr.Packet(pr.READING, seq, values, flags=pr.LOCKSTEP, ack=seq - 1, t_send_ns=-5, t_echo_ns=7))


def test_round_trip_and_layout():
    p = pr.Packet(pr.COMMAND, 0xFFFFFFFF, (0.5, -1e-300, 3.0, -4.25, 1e300, 0.0), flags=pr.RAMP, ack=9,
                  t_send_ns=-(2**62), t_echo_ns=2**62)
    data = pr.pack(p)
    assert len(data) == pr.PACKET_SIZE == 88
    assert data[:4] == b"SDYN" and struct.unpack_from("<HH", data, 4) == (1, pr.COMMAND)
    assert struct.unpack_from("<I", data, 84)[0] == zlib.crc32(data[:84])
    assert struct.unpack_from("<6d", data, 36) == p.values
    assert pr.Receiver((pr.COMMAND,)).accept(data) == p


def _corrupt(data: bytes, offset: int, crc: bool = False) -> bytes:
    out = bytearray(data)
    out[offset] ^= 0x40
    if crc:
        out[84:] = struct.pack("<I", zlib.crc32(bytes(out[:84])))
    return bytes(out)


def test_faults_rejected_and_counted():
    rx = pr.Receiver((pr.READING,))
    nan = bytearray(_reading(9))
    nan[36:44] = struct.pack("<d", math.nan)
    nan[84:] = struct.pack("<I", zlib.crc32(bytes(nan[:84])))
    cases = [(_reading(1), "accepted"), (_reading(1), "duplicate"), (_reading(2)[:60], "bad_length"),
             (_reading(2) + b"\0", "bad_length"), (_corrupt(_reading(2), 0), "bad_magic"),
             (_corrupt(_reading(2), 40), "bad_crc"), (_corrupt(_reading(2), 4, crc=True), "bad_version"),
             (pr.pack(pr.Packet(pr.COMMAND, 2)), "bad_kind"), (bytes(nan), "bad_value"),
             (_reading(4), "accepted"), (_reading(3), "reordered"), (_reading(7), "accepted")]
    for data, reason in cases:
        before = rx.counters.as_dict()
        got = rx.accept(data)
        after = rx.counters.as_dict()
        assert (got is not None) == (reason == "accepted"), reason
        assert after[reason] == before[reason] + 1, reason
    assert rx.counters.lost == 2 + 2          # 1 -> 4 skipped 2 and 3, 4 -> 7 skipped 5 and 6
    assert rx.counters.rejected == 9 and rx.counters.accepted == 3


def test_pack_refuses_out_of_range_fields():
    with pytest.raises(Exception, match="seq"):
        pr.pack(pr.Packet(pr.READING, -1))
    with pytest.raises(Exception, match="kind"):
        pr.pack(pr.Packet(9, 1))


class _CPacket(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint32), ("flags", ctypes.c_uint32), ("seq", ctypes.c_uint32),
                ("ack", ctypes.c_uint32), ("t_send_ns", ctypes.c_int64), ("t_echo_ns", ctypes.c_int64),
                ("values", ctypes.c_double * 6)]


class _CReceiver(ctypes.Structure):
    _fields_ = [("counters", ctypes.c_long * 11), ("expect_mask", ctypes.c_uint32), ("last_seq", ctypes.c_uint32),
                ("have_last", ctypes.c_int)]


@pytest.fixture(scope="module")
def c_protocol(tmp_path_factory):
    need_compiler()
    folder = tmp_path_factory.mktemp("protocol")
    src = resources.files("stewart_dyn.deploy") / "templates"
    for name in ("protocol.c", "protocol.h"):
        (folder / name).write_text((src / name).read_text())
    lib = folder / "protocol.so"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-fPIC", "-shared", str(folder / "protocol.c"),
                    "-o", str(lib), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


def test_c_packet_equals_python(c_protocol):
    p = pr.Packet(pr.READING, 77, (1.25, -2.5, 1e-9, 3.0, 4.0, -0.0), flags=3, ack=76, t_send_ns=123456789012,
                  t_echo_ns=-4)
    cp = _CPacket(p.kind, p.flags, p.seq, p.ack, p.t_send_ns, p.t_echo_ns, (ctypes.c_double * 6)(*p.values))
    out = (ctypes.c_ubyte * 88)()
    c_protocol.sd_pack(ctypes.byref(cp), out)
    assert bytes(out) == pr.pack(p)
    c_protocol.sd_crc32.restype = ctypes.c_uint32
    blob = bytes(range(256)) * 3
    assert c_protocol.sd_crc32(blob, ctypes.c_size_t(len(blob))) == zlib.crc32(blob)


def test_c_receiver_counts_as_python(c_protocol):
    stream = [_reading(1), _reading(1), _reading(2)[:60], _corrupt(_reading(2), 0), _corrupt(_reading(2), 40),
              _corrupt(_reading(2), 4, crc=True), pr.pack(pr.Packet(pr.COMMAND, 2)), _reading(4), _reading(3),
              _reading(7)]
    py, c = pr.Receiver((pr.READING,)), _CReceiver(expect_mask=1 << pr.READING)
    for data in stream:
        got = _CPacket()
        status = c_protocol.sd_accept(ctypes.byref(c), data, ctypes.c_long(len(data)), ctypes.byref(got))
        expected = py.accept(data)
        assert (status == 1) == (expected is not None)
        if expected is not None:
            assert (got.seq, tuple(got.values)) == (expected.seq, expected.values)
    names = ("accepted", "bad_length", "bad_magic", "bad_crc", "bad_version", "bad_kind", "bad_value", "duplicate",
             "reordered", "lost", "foreign")
    assert dict(zip(names, c.counters)) == {n: getattr(py.counters, n) for n in names}
