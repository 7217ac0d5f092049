r"""The UDP packet between the real-time controller and the rig (simulated or real).

One datagram of :data:`PACKET_SIZE` = 88 bytes, every field little-endian:

======  ====  ============  ==============================================================
offset  size  field         meaning
======  ====  ============  ==============================================================
0       4     magic         :data:`MAGIC` = 0x4E594453 (the bytes ``S D Y N``)
4       2     version       :data:`VERSION` (1)
6       2     kind          1 HELLO (controller -> rig: start me), 2 READING (rig ->
                            controller: leg lengths, m), 3 COMMAND (controller -> rig: valve
                            commands, V), 4 BYE (controller -> rig: the run is over)
8       4     flags         bit 0 INITIAL (the reading at rest the observer starts from),
                            bit 1 LOCKSTEP (the rig steps one period per command), bit 2
                            RAMP (a command ramping to zero: watchdog or end of run)
12      4     seq           the sender's packet counter, +1 per packet of this kind
16      4     ack           COMMAND: seq of the reading it answers; READING: seq of the
                            command that acted over the period just simulated (0: none)
20      8     t_send_ns     sender's CLOCK_MONOTONIC at sending (ns, signed)
28      8     t_echo_ns     COMMAND: t_send_ns of the reading it answers (so the rig
                            measures the round trip on its own clock); otherwise 0
36      48    values        6 x float64 (IEEE 754 binary64)
84      4     crc32         CRC-32 (IEEE 802.3, :func:`zlib.crc32`) of bytes 0-83
======  ====  ============  ==============================================================

A receiver (:class:`Receiver`) drops, and counts by reason, a datagram that is not 88 bytes
(``bad_length``: truncated or padded), has another magic, a wrong CRC, another version, a
kind it does not expect, a non-finite value, or a sequence number not above the last one
accepted (``duplicate`` if equal, ``reordered`` if below); a jump of the sequence counts
the packets in between as ``lost``.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from ..core.exceptions import InputError

MAGIC = 0x4E594453
VERSION = 1
HELLO, READING, COMMAND, BYE = 1, 2, 3, 4
KINDS = {HELLO: "hello", READING: "reading", COMMAND: "command", BYE: "bye"}
INITIAL, LOCKSTEP, RAMP = 1, 2, 4
_HEADER = struct.Struct("<IHHIIIqq6d")
PACKET_SIZE = _HEADER.size + 4
_U32 = 0xFFFFFFFF


@dataclass(frozen=True)
class Packet:
    """One decoded datagram (fields of the module's table; ``values`` 6 floats)."""

    kind: int
    seq: int
    values: tuple[float, ...] = (0.0,) * 6
    flags: int = 0
    ack: int = 0
    t_send_ns: int = 0
    t_echo_ns: int = 0


def pack(p: Packet) -> bytes:
    """The 88 bytes of ``p``; an InputError for a field out of its range."""
    if p.kind not in KINDS:
        raise InputError(f"packet kind must be one of {sorted(KINDS)}, got {p.kind!r}")
    for name in ("seq", "ack", "flags"):
        v = getattr(p, name)
        if not 0 <= v <= _U32:
            raise InputError(f"packet {name} must be in [0, 2^32 - 1], got {v!r}")
    if len(p.values) != 6:
        raise InputError(f"a packet carries 6 values, got {len(p.values)}")
    body = _HEADER.pack(MAGIC, VERSION, p.kind, p.flags, p.seq, p.ack, p.t_send_ns, p.t_echo_ns,
                        *(float(v) for v in p.values))
    return body + struct.pack("<I", zlib.crc32(body))


@dataclass
class Counters:
    """Datagrams accepted and rejected, by reason (module docstring)."""

    accepted: int = 0
    bad_length: int = 0
    bad_magic: int = 0
    bad_crc: int = 0
    bad_version: int = 0
    bad_kind: int = 0
    bad_value: int = 0
    duplicate: int = 0
    reordered: int = 0
    lost: int = 0
    foreign: int = 0

    @property
    def rejected(self) -> int:
        """Datagrams dropped (every reason but ``lost``, which were never received)."""
        return sum(v for k, v in asdict(self).items() if k not in ("accepted", "lost"))

    def as_dict(self) -> dict[str, int]:
        return {**asdict(self), "rejected": self.rejected}


def _decode(data: bytes, counters: Counters) -> Packet | None:
    """The packet of ``data`` if its length, magic, CRC, version and values are valid."""
    if len(data) != PACKET_SIZE:
        counters.bad_length += 1
        return None
    fields = _HEADER.unpack_from(data)
    if fields[0] != MAGIC:
        counters.bad_magic += 1
        return None
    if struct.unpack_from("<I", data, _HEADER.size)[0] != zlib.crc32(data[:_HEADER.size]):
        counters.bad_crc += 1
        return None
    if fields[1] != VERSION:
        counters.bad_version += 1
        return None
    values = fields[8:]
    if not all(math.isfinite(v) for v in values):
        counters.bad_value += 1
        return None
    return Packet(kind=fields[2], flags=fields[3], seq=fields[4], ack=fields[5], t_send_ns=fields[6],
                  t_echo_ns=fields[7], values=tuple(values))


@dataclass
class Receiver:
    """Validates the datagrams of one peer and one stream of sequence numbers.

    ``expect``: the kinds accepted (others count as ``bad_kind``); every accepted packet's
    ``seq`` must exceed the last one's (:meth:`accept`). :meth:`restart` forgets the last
    sequence number (a new session).
    """

    expect: tuple[int, ...]
    counters: Counters = field(default_factory=Counters)
    last_seq: int | None = None

    def accept(self, data: bytes) -> Packet | None:
        """The valid packet of ``data``, or ``None`` (counted in :attr:`counters`)."""
        p = _decode(data, self.counters)
        if p is None:
            return None
        if p.kind not in self.expect:
            self.counters.bad_kind += 1
            return None
        if p.kind in (COMMAND, READING) and self.last_seq is not None:
            if p.seq == self.last_seq:
                self.counters.duplicate += 1
                return None
            if p.seq < self.last_seq:
                self.counters.reordered += 1
                return None
            self.counters.lost += p.seq - self.last_seq - 1
        if p.kind in (COMMAND, READING):
            self.last_seq = p.seq
        self.counters.accepted += 1
        return p

    def restart(self) -> None:
        self.last_seq = None


def values_of(p: Packet) -> np.ndarray:
    """The packet's six values as a float64 array."""
    return np.array(p.values, dtype=float)


__all__ = ["MAGIC", "VERSION", "PACKET_SIZE", "HELLO", "READING", "COMMAND", "BYE", "INITIAL", "LOCKSTEP",
           "RAMP", "Packet", "pack", "Counters", "Receiver", "values_of"]
