"""Many unsigned MAVLink 2 packets of one message type at once, as pymavlink packs them.

Where it sits: the fleet's broadcasts and heartbeats
(:class:`~atm_dnf.surveillance.codec.Broadcaster`,
:class:`~atm_dnf.surveillance.heartbeat.HeartbeatBeacon`) send, at one instant, one
packet of the same type per aircraft; unsigned, :class:`PacketArrays` packs them
together from arrays with pymavlink's own tables instead of building and packing
one message object per aircraft:

* the payload layout is the type's ``unpacker`` (its ``struct`` format, fields in
  ``ordered_fieldnames`` order) read as a numpy structured dtype
  (:func:`payload_dtype`), so the payload bytes are ``struct.pack``'s;
* MAVLink 2 framing as ``MAVLink_message._pack`` does it: trailing zero bytes of
  the payload trimmed (at least one byte kept), the 10-byte header (0xFD, length,
  no flags, sequence number, system id, component id, 24-bit message id), and the
  CRC (X.25, pymavlink's ``x25crc``) of header and payload followed by the type's
  ``crc_extra``, for all packets in one compiled loop
  (:mod:`~atm_dnf.surveillance.frame_kernel`).

The packets are byte-identical to ``message.pack(mav)`` (tested on random, seeded
states, sequence numbers and system ids, for every type used). Values that
``struct.pack`` would refuse (an integer out of its field's range, a non-integer in
an integer field, a float beyond float32) are not packed here: :meth:`PacketArrays.pack`
returns None and the caller packs with pymavlink, which raises as before. Signed
packets always go through pymavlink (:mod:`atm_dnf.surveillance.signing`).

:meth:`PacketArrays.unpack` is the reverse for plain packets of the type (the
checks of :func:`~atm_dnf.surveillance.fleet_broadcast.unpack_plain`: unsigned
MAVLink 2, length, message id, CRC), returning the payloads as one structured array.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from atm_dnf.surveillance.frame_kernel import (
    CRC_BYTES,
    HEADER_BYTES,
    frame_packets,
    read_packets,
    read_pairs,
)

_STRUCT_CODES = {
    "B": "u1",
    "b": "i1",
    "H": "u2",
    "h": "i2",
    "I": "u4",
    "i": "i4",
    "Q": "u8",
    "q": "i8",
    "f": "f4",
    "d": "f8",
}
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_KINDS_TAKEN = {"S": "S", "i": "iub", "u": "iub", "f": "iubf", "d": "iubf"}
"""numpy dtype kinds of the values each field kind takes ("f": float32, "d": float64)."""


def _scalar_fits(value: Any, kind: str, lo: int, hi: int) -> bool:
    """Whether ``struct.pack`` takes the Python value ``value`` for a field of ``kind``."""
    if kind == "S":
        return isinstance(value, bytes)
    if kind in "iu":
        return isinstance(value, int) and lo <= value <= hi
    if not isinstance(value, int | float):
        return False
    return kind != "f" or abs(value) <= _FLOAT32_MAX


def payload_dtype(message_class: Any) -> np.dtype:
    """The payload of a pymavlink message type as a packed little-endian structured dtype.

    Fields are named and ordered as the type's ``ordered_fieldnames`` (wire order);
    ``char[n]`` fields are ``S<n>``. Types with numeric array fields are not supported.

    Raises
    ------
    ValueError
        If the type's ``unpacker`` format is not a little-endian list of scalars and
        strings, or its size differs from the dtype's.
    """
    fmt = message_class.unpacker.format
    tokens = re.findall(r"(\d*)([a-zA-Z])", fmt[1:])
    names = list(message_class.ordered_fieldnames)
    if not fmt.startswith("<") or len(tokens) != len(names):
        raise ValueError(f"{message_class.msgname}: unsupported payload format {fmt!r}")
    formats = []
    for count, code in tokens:
        if code == "s":
            formats.append(f"S{int(count or 1)}")
        elif code in _STRUCT_CODES and not count:
            formats.append("<" + _STRUCT_CODES[code])
        else:
            raise ValueError(f"{message_class.msgname}: unsupported payload field {count}{code}")
    dtype = np.dtype({"names": names, "formats": formats})
    if dtype.itemsize != message_class.unpacker.size:
        raise ValueError(f"{message_class.msgname}: payload size {dtype.itemsize} != struct's")
    return dtype


class PacketArrays:
    """Packs and unpacks unsigned MAVLink 2 packets of one message type as arrays.

    Parameters
    ----------
    message_class : pymavlink message class
        E.g. ``common.MAVLink_attitude_message``.
    """

    def __init__(self, message_class: Any) -> None:
        self.message_class = message_class
        self.dtype = payload_dtype(message_class)
        self.size = self.dtype.itemsize
        self.msg_id = int(message_class.id)
        self.crc_extra = int(message_class.crc_extra)
        self._msg_id_bytes = self.msg_id.to_bytes(3, "little")
        self._fields: list[tuple[str, str, tuple[int, int]]] = []  # (name, kind, int range)
        for name in self.dtype.names or ():
            f = self.dtype.fields[name][0]  # type: ignore[index]
            info = np.iinfo(f) if f.kind in "iu" else None
            bounds = (int(info.min), int(info.max)) if info is not None else (0, 0)
            kind = f.kind if f.kind != "f" else ("f" if f.itemsize == 4 else "d")
            self._fields.append((name, kind, bounds))

    def payloads(self, columns: Mapping[str, Any], n: int) -> np.ndarray | None:
        """The (n,) structured payloads of ``columns`` (field name -> scalar or (n,) values),
        or None if ``struct.pack`` would refuse some value (an integer out of its field's
        range or of another type, a number beyond float32, a string where no bytes are)."""
        values: list[Any] = []
        ints: list[np.ndarray] = []
        int_bounds: list[tuple[int, int]] = []
        floats: list[np.ndarray] = []
        for name, kind, (lo, hi) in self._fields:
            value = columns[name]
            if not isinstance(value, np.ndarray):  # one value for every row: checked here
                if not _scalar_fits(value, kind, lo, hi):
                    return None
            elif value.shape != (n,) or value.dtype.kind not in _KINDS_TAKEN[kind]:
                return None
            elif kind in ("i", "u"):
                ints.append(value)
                int_bounds.append((lo, hi))
            elif kind == "f":
                floats.append(value)
            values.append(value)
        if ints:
            lo_, hi_ = np.array(int_bounds, dtype=np.int64).T
            table = np.stack(ints)
            if ((table < lo_[:, None]) | (table > hi_[:, None])).any():
                return None
        # float32: struct refuses what overflows it (NaN and inf also go to pymavlink)
        if floats and not np.abs(np.stack(floats)).max() <= _FLOAT32_MAX:
            return None
        rec = np.zeros(n, dtype=self.dtype)
        for (name, _, _), value in zip(self._fields, values, strict=True):
            rec[name] = value
        return rec

    def pack(
        self,
        columns: Mapping[str, Any],
        seq: Sequence[int],
        system_id: Sequence[int],
        component_id: int,
    ) -> list[bytes] | None:
        """One unsigned MAVLink 2 packet per row: ``message.pack(mav)`` of each.

        Parameters
        ----------
        columns : mapping of str to scalar or array, shape (M,)
            Every payload field by name (pymavlink's field names; ``char[n]`` as bytes).
        seq, system_id : sequence of int, length M
            Header sequence number (0..255) and system id of each packet.
        component_id : int
            Header component id of every packet.

        Returns
        -------
        list of bytes, length M, or None
            None if ``struct.pack`` would refuse some value (pack with pymavlink).
        """
        rec = self.payloads(columns, len(seq))
        if rec is None:
            return None
        return self.frame(rec, seq, system_id, component_id)

    def frame(self, rec: np.ndarray, seq: Any, system_id: Any, component_id: int) -> list[bytes]:
        """The packets of filled payloads ``rec`` (:attr:`dtype`, shape (M,)), as :meth:`pack`
        (``seq`` and ``system_id``: M integers each)."""
        m = len(rec)
        size = self.size
        out = np.empty((m, HEADER_BYTES + size + CRC_BYTES), dtype=np.uint8)
        lengths = np.empty(m, dtype=np.int64)
        frame_packets(
            rec.view(np.uint8).reshape(m, size),
            np.asarray(seq, dtype=np.int64),
            np.asarray(system_id, dtype=np.int64),
            component_id,
            self.msg_id,
            self.crc_extra,
            out,
            lengths,
        )
        blob, width = out.tobytes(), out.shape[1]
        starts = range(0, m * width, width)
        return [blob[a : a + n] for a, n in zip(starts, lengths.tolist(), strict=True)]

    def unpack(self, packets: Sequence[bytes]) -> tuple[np.ndarray, np.ndarray] | None:
        """Payloads and system ids of plain packets of this type, or None if some packet is not.

        Plain: unsigned MAVLink 2, length byte matching the packet, this message id,
        valid CRC (the checks of ``unpack_plain``); payloads zero-padded to full size.

        Returns
        -------
        payloads : ndarray, structured :attr:`dtype`, shape (M,)
        system_id : ndarray of int64, shape (M,)
        """
        m = len(packets)
        lengths = np.array([len(p) for p in packets], dtype=np.int64)
        starts = np.zeros(m, dtype=np.int64)
        np.cumsum(lengths[:-1], out=starts[1:])
        blob = np.frombuffer(b"".join(packets), dtype=np.uint8)
        payloads = np.empty(m, dtype=self.dtype)
        sysids = np.empty(m, dtype=np.int64)
        ok = read_packets(
            blob,
            starts,
            lengths,
            self.msg_id,
            self.crc_extra,
            payloads.view(np.uint8).reshape(m, self.size),
            sysids,
        )
        return (payloads, sysids) if ok else None


def unpack_pairs(
    first: PacketArrays, second: PacketArrays, datagrams: Sequence[Sequence[bytes]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """:meth:`PacketArrays.unpack` of M datagrams of exactly two packets each, a packet of
    ``first``'s type then one of ``second``'s, with one compiled call.

    Returns
    -------
    first_payloads, second_payloads : structured ndarray, shape (M,)
        The payloads (``first.dtype``, ``second.dtype``).
    system_id : ndarray of int64, shape (M,)
    None
        If some packet is not plain or not of its type, or the two system ids of a
        datagram differ (where the two ``unpack`` calls would give None or differing
        system ids).
    """
    m = len(datagrams)
    flat = [p for d in datagrams for p in d]
    if len(flat) != 2 * m:
        return None
    lengths = np.array([len(p) for p in flat], dtype=np.int64)
    blob = np.frombuffer(b"".join(flat), dtype=np.uint8)
    a, b = np.empty(m, dtype=first.dtype), np.empty(m, dtype=second.dtype)
    sysids = np.empty(m, dtype=np.int64)
    ok = read_pairs(
        blob,
        lengths,
        first.msg_id,
        first.crc_extra,
        second.msg_id,
        second.crc_extra,
        a.view(np.uint8).reshape(m, first.size),
        b.view(np.uint8).reshape(m, second.size),
        sysids,
    )
    return (a, b, sysids) if ok else None
