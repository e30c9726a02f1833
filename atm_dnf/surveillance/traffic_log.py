"""Every packet put on the air, in ``.tlog`` format, and optionally a live copy of it.

Where it sits: each MAVLink surveillance records what it transmits (fleet
broadcasts, heartbeats, intruders) in one :class:`TrafficLog`; its bytes become
the run folder's ``traffic.tlog``. A ``.tlog`` is the format of MAVProxy,
QGroundControl and Mission Planner telemetry logs: per packet,
``[uint64 big-endian UNIX time in us][raw MAVLink packet]``.

A :class:`PacketSink` given to the log (``atm-dnf run --mavlink-out``,
:class:`atm_dnf.transport.ground_station.GroundStationStream`) receives every
recorded packet as it is recorded; what it does with them cannot change the
run.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Protocol

_STAMP = struct.Struct(">Q")
US_PER_S = 1e6


class PacketSink(Protocol):
    """Receives the packets a run transmits, as it transmits them."""

    def send(self, t_s: float, packets: Sequence[bytes]) -> None:
        """Packets transmitted at simulated time ``t_s`` [s]."""

    def close(self) -> None:
        """No more packets."""


class TrafficLog:
    """The ``.tlog`` of one surveillance.

    Parameters
    ----------
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s] (the time stamps).
    sink : PacketSink or None
        Also gets every recorded packet.
    """

    def __init__(self, epoch_unix_s: float, sink: PacketSink | None = None) -> None:
        self.epoch_unix_s = float(epoch_unix_s)
        self.sink = sink
        self._data = bytearray()

    def record(self, t_s: float, packets: Sequence[bytes]) -> None:
        """Append ``packets`` transmitted at ``t_s`` [s] (and hand them to the sink)."""
        stamp = _STAMP.pack(round((self.epoch_unix_s + t_s) * US_PER_S))
        if packets:  # [stamp][packet] per packet
            self._data += stamp + stamp.join(packets)
        if self.sink is not None:
            self.sink.send(t_s, packets)

    def __len__(self) -> int:
        return len(self._data)

    def to_bytes(self) -> bytes:
        """The log so far."""
        return bytes(self._data)


def split_tlog(data: bytes) -> list[tuple[int, bytes]]:
    """``(UNIX time [us], packet)`` of every packet of a ``.tlog``, in file order.

    Packet lengths come from the MAVLink header (v1 or v2, signed or not); a
    truncated last packet is returned as it is.
    """
    out: list[tuple[int, bytes]] = []
    pos = 0
    while pos + _STAMP.size < len(data):
        (stamp,) = _STAMP.unpack_from(data, pos)
        pos += _STAMP.size
        length = packet_length(data, pos)
        out.append((stamp, data[pos : pos + length]))
        pos += length
    return out


def packet_length(data: bytes, pos: int) -> int:
    """Length of the MAVLink packet starting at ``pos`` (v1 or v2, signed or not;
    at most the bytes left)."""
    left = len(data) - pos
    if left < 3:
        return left
    if data[pos] == 0xFD:
        signed = data[pos + 2] & 0x01
        return min(left, 10 + data[pos + 1] + 2 + (13 if signed else 0))
    return min(left, 6 + data[pos + 1] + 2)
