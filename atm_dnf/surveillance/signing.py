"""MAVLink 2 signing and the robust receive path.

Where it sits: every datagram a receiver gets goes through
:meth:`SecureMAVLink.parse_datagram`, which never raises on garbage and says
why it rejected a packet. With a secret key, unsigned packets, packets signed
with another key and replayed packets are rejected.

The pymavlink 2.4.50 flaw and its fix: ``MAVLink.check_signature`` stores a
packet's timestamp for its stream *before* it verifies the signature, so one
forged packet carrying a future timestamp makes every later genuine packet of
that stream look like a replay (a lock-out). :class:`SecureMAVLink` verifies
the signature first and only then applies the timestamp rule, which lives in
:class:`ReplayGuard` so that a receiver fed by a shared decoder applies exactly
the same rule (see :mod:`atm_dnf.surveillance.mavlink_surveillance`).

Signing timestamps are in units of 10 us since 2015-01-01 00:00:00 UTC
(MAVLink's definition); the simulation derives them from the simulated clock
(:func:`signing_timestamp`), so runs are reproducible.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common

SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01T00:00:00Z
TICKS_PER_S = 100_000  # signing timestamp units [1 / s] (10 us)
NEW_STREAM_WINDOW = 6_000 * 1_000  # [10 us] = 60 s, pymavlink's window for a new stream
DEFAULT_EPOCH_UNIX_S = 1_704_067_200  # 2024-01-01T00:00:00Z: simulated t = 0

_IFLAG_SIGNED = common.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = common.MAVLINK_SIGNATURE_BLOCK_LEN
_TS_UNPACK = struct.Struct("<IH")

# Rejection reasons (also the suffix of the SurveillanceEvent kind "rejected_<reason>").
UNSIGNED = "unsigned"
BAD_SIGNATURE = "bad_signature"
REPLAY = "replay"
MALFORMED = "malformed"


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte MAVLink 2 secret key of a scenario: SHA-256 of the UTF-8 passphrase."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def signing_timestamp(t_s: float, epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S) -> int:
    """Signing timestamp [10 us since 2015-01-01] at simulated time ``t_s`` [s].

    Simulated time 0 is the UNIX time ``epoch_unix_s`` [s].
    """
    return round((epoch_unix_s - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S) + round(t_s * TICKS_PER_S)


def packet_signature_fields(packet: bytes | bytearray) -> tuple[int, int] | None:
    """``(link_id, timestamp)`` of a signed MAVLink 2 packet, or None if unsigned."""
    if len(packet) < 10 + _SIGNATURE_LEN or packet[0] != common.PROTOCOL_MARKER_V2:
        return None
    if not packet[2] & _IFLAG_SIGNED:
        return None
    tlow, thigh = _TS_UNPACK.unpack(bytes(packet[-12:-6]))
    return int(packet[-13]), tlow + (thigh << 32)


@dataclass
class ReplayGuard:
    """Per-receiver timestamp rule of MAVLink 2 signing (applied after the signature).

    A stream is ``(link_id, system_id, component_id)``. A packet is accepted if
    its timestamp is greater than the last accepted one of its stream, or, for
    a stream not seen before, if it is at most one minute behind the newest
    timestamp this receiver has accepted. This is pymavlink's rule, minus its
    flaw (only *verified* packets reach it).
    """

    stream_timestamps: dict[tuple[int, int, int], int] = field(default_factory=dict)
    timestamp: int = 0

    def accept(self, stream: tuple[int, int, int], timestamp: int) -> bool:
        """Apply the rule to a verified packet; record it if accepted."""
        last = self.stream_timestamps.get(stream)
        if last is not None:
            if timestamp <= last:
                return False
        elif timestamp + NEW_STREAM_WINDOW < self.timestamp:
            return False
        self.stream_timestamps[stream] = timestamp
        self.timestamp = max(self.timestamp, timestamp)
        return True


def verify_signature(key: bytes, packet: bytes | bytearray) -> bool:
    """Whether the 6-byte signature of a signed MAVLink 2 packet matches ``key``."""
    digest = hashlib.sha256(key + bytes(packet[:-6])).digest()[:6]
    return hmac.compare_digest(digest, bytes(packet[-6:]))


@dataclass(frozen=True)
class _BadBytes:
    """Stand-in for pymavlink's BAD_DATA message when classifying a rejection."""

    data: bytes


@dataclass(frozen=True)
class Rejection:
    """A packet (or a run of bytes) that was not accepted, and why."""

    reason: str
    detail: str
    system_id: int | None = None


class SecureMAVLink(common.MAVLink):
    """``common.MAVLink`` with the signature checked before the timestamp.

    Parameters
    ----------
    system_id, component_id : int
        Identity used when this object packs messages.
    key : bytes or None
        32-byte secret key. With a key, outgoing packets are signed if
        ``sign_outgoing`` and incoming packets must carry a valid signature.
    guard : ReplayGuard or None
        Timestamp rule for incoming signed packets. None means *verify only*:
        the signature is checked but no timestamp rule is applied (the shared
        decoder of :class:`MavlinkSurveillance`, whose receivers each apply
        their own guard afterwards).
    sign_outgoing : bool
        Sign packed messages (needs a key).
    link_id : int
        Link id written into outgoing signatures.
    """

    seq: int  # set by common.MAVLink.__init__

    def __init__(
        self,
        system_id: int = 0,
        component_id: int = 0,
        *,
        key: bytes | None = None,
        guard: ReplayGuard | None = None,
        sign_outgoing: bool = False,
        link_id: int = 0,
    ) -> None:
        super().__init__(None, srcSystem=system_id, srcComponent=component_id)
        self.robust_parsing = True
        self.guard = guard
        if key is not None:
            if len(key) != 32:
                raise ValueError(f"key: expected 32 bytes, got {len(key)}")
            self.signing.secret_key = key
            self.signing.sign_outgoing = sign_outgoing
            self.signing.link_id = link_id
        elif sign_outgoing:
            raise ValueError("sign_outgoing needs a key")
        self._last_reject: str | None = None

    # pymavlink calls this for every signed packet once a key is set.
    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        key = self.signing.secret_key
        if key is None or not verify_signature(key, msgbuf):
            self._last_reject = BAD_SIGNATURE
            return False
        if self.guard is not None:
            link_id = int(msgbuf[-13])
            tlow, thigh = _TS_UNPACK.unpack(bytes(msgbuf[-12:-6]))
            if not self.guard.accept((link_id, srcSystem, srcComponent), tlow + (thigh << 32)):
                self._last_reject = REPLAY
                return False
        return True

    def pack(self, message: Any) -> bytes:
        """Wire bytes of ``message`` (signed if configured); advances the sequence number."""
        data: bytes = message.pack(self)
        self.seq = (self.seq + 1) % 256
        return data

    def parse_datagram(self, data: bytes) -> tuple[list[Any], list[Rejection]]:
        """Decode every packet of one datagram; never raises.

        Parser state is reset first, so a truncated packet at the end of one
        datagram cannot swallow the start of the next.

        Returns
        -------
        messages : list of pymavlink messages
            Packets that passed CRC, signature and timestamp checks (of any
            message type; unknown ids come back as ``UNKNOWN_<id>``).
        rejections : list of Rejection
            One per rejected packet or run of unparseable bytes.
        """
        self.buf = bytearray()
        self.buf_index = 0
        self.expected_length = common.HEADER_LEN_V1 + 2
        self.have_prefix_error = False
        messages: list[Any] = []
        rejections: list[Rejection] = []
        chunk: bytes = bytes(data)
        for _ in range(len(data) + 1):  # each call consumes >= 1 byte or returns None
            self._last_reject = None
            try:
                msg = self.parse_char(chunk)
            except Exception as err:  # pymavlink raises more than MAVError on garbage
                rejections.append(Rejection(MALFORMED, f"{type(err).__name__}: {err}"))
                break
            chunk = b""
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                rejections.append(self._classify(reason, msg))
                continue
            messages.append(msg)
        if self.buf_len() > 0:
            rejections.append(Rejection(MALFORMED, f"{self.buf_len()} trailing bytes"))
        return messages, rejections

    def decode_packets(self, packets: Sequence[bytes]) -> tuple[list[Any], list[Rejection]]:
        """Decode packets whose boundaries are known (a datagram as its sender built it).

        Same checks as :meth:`parse_datagram` (length, CRC, signature, replay rule)
        through pymavlink's ``decode``, without the byte-stream parser: the fast
        path for the fleet's own broadcasts. Never raises.
        """
        messages: list[Any] = []
        rejections: list[Rejection] = []
        for packet in packets:
            self._last_reject = None
            if len(packet) < 8 or packet[0] not in (
                common.PROTOCOL_MARKER_V1,
                common.PROTOCOL_MARKER_V2,
            ):
                rejections.append(Rejection(MALFORMED, "not a MAVLink packet"))
                continue
            if packet[0] == common.PROTOCOL_MARKER_V2 and packet[2] & ~_IFLAG_SIGNED:
                rejections.append(Rejection(MALFORMED, "unknown incompat flags", int(packet[5])))
                continue
            try:
                msg = self.decode(bytearray(packet))
            except common.MAVError as err:
                rejections.append(self._classify(err.message, _BadBytes(packet)))
                continue
            except Exception as err:
                rejections.append(Rejection(MALFORMED, f"{type(err).__name__}: {err}"))
                continue
            messages.append(msg)
        return messages, rejections

    def _classify(self, reason: str, msg: Any) -> Rejection:
        raw = bytes(getattr(msg, "data", b""))
        sysid = int(raw[5]) if len(raw) > 5 and raw[0] == common.PROTOCOL_MARKER_V2 else None
        if reason == "Invalid signature":
            kind = self._last_reject or UNSIGNED
            return Rejection(kind, f"{kind} packet", sysid)
        return Rejection(MALFORMED, str(reason)[:120], sysid)
