"""MAVLink 2 framing of many unsigned packets at once, as compiled loops.

Where it sits: :class:`~atm_dnf.surveillance.packet_arrays.PacketArrays` packs and
unpacks the packets of one broadcast instant (16 aircraft: 16 packets per message
type) with these kernels. Per packet, the work is a 10-byte header and a CRC over
some 40 bytes; done packet by packet in Python (pymavlink's ``x25crc`` object and
slicing) it cost more than the rest of a broadcast's encoding, so it is one loop
over all packets here.

The CRC is CRC-16/MCRF4XX (X.25), pymavlink's ``x25crc`` (``_x25crc_slow``'s loop,
which its ``fastcrc`` path equals), tested against ``x25crc`` on random data and,
through the packets, against pymavlink's ``pack`` byte for byte.
"""

from __future__ import annotations

import numpy as np
from numba import njit

X25_START = 0xFFFF
MAGIC_V2 = 0xFD
HEADER_BYTES = 10
CRC_BYTES = 2


@njit(cache=True)
def x25_crc(data: np.ndarray, start: int, stop: int, extra: int) -> int:
    """CRC-16/MCRF4XX of ``data[start:stop]`` followed by the byte ``extra`` (uint8 array)."""
    crc = X25_START
    for i in range(start, stop + 1):
        b = int(data[i]) if i < stop else extra  # a Python int without the JIT too
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@njit(cache=True)
def frame_packets(
    payload: np.ndarray,
    seq: np.ndarray,
    system_id: np.ndarray,
    component_id: int,
    msg_id: int,
    crc_extra: int,
    out: np.ndarray,
    lengths: np.ndarray,
) -> None:
    """Unsigned MAVLink 2 packets of M payloads of one message type.

    Parameters
    ----------
    payload : ndarray of uint8, shape (M, P)
        Full-size payloads (``struct.pack`` of each).
    seq, system_id : ndarray of int64, shape (M,)
        Header sequence number and system id of each packet.
    component_id, msg_id, crc_extra : int
        Header component id, 24-bit message id and the type's CRC extra byte.
    out : ndarray of uint8, shape (M, 10 + P + 2)
        Set to: each packet in its row, from column 0 (trailing zeros of the
        payload trimmed, at least one byte kept, as MAVLink 2 sends it).
    lengths : ndarray of int64, shape (M,)
        Set to: the length of each packet [bytes].
    """
    m, size = payload.shape
    for r in range(m):
        plen = size
        while plen > 1 and payload[r, plen - 1] == 0:
            plen -= 1
        row = out[r]
        row[0] = MAGIC_V2
        row[1] = plen
        row[2] = 0
        row[3] = 0
        row[4] = seq[r]
        row[5] = system_id[r]
        row[6] = component_id
        row[7] = msg_id & 0xFF
        row[8] = (msg_id >> 8) & 0xFF
        row[9] = (msg_id >> 16) & 0xFF
        for i in range(plen):
            row[HEADER_BYTES + i] = payload[r, i]
        end = HEADER_BYTES + plen
        crc = x25_crc(row, 1, end, crc_extra)
        row[end] = crc & 0xFF
        row[end + 1] = crc >> 8
        lengths[r] = end + CRC_BYTES


@njit(cache=True)
def read_packets(
    blob: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
    msg_id: int,
    crc_extra: int,
    payload: np.ndarray,
    system_id: np.ndarray,
) -> bool:
    """Check and read M unsigned MAVLink 2 packets of one message type.

    Parameters
    ----------
    blob : ndarray of uint8
        The packets back to back.
    starts, lengths : ndarray of int64, shape (M,)
        Where each packet starts in ``blob`` and its length [bytes].
    msg_id, crc_extra : int
        The expected message id and its CRC extra byte.
    payload : ndarray of uint8, shape (M, P)
        Set to: each payload, zero-padded to the full size P (longer ones cut).
    system_id : ndarray of int64, shape (M,)
        Set to: each header's system id.

    Returns
    -------
    bool
        Every packet is MAVLink 2, unsigned (no incompatibility flag), its length
        byte matches, its message id is ``msg_id`` and its CRC is right.
    """
    m, size = payload.shape
    for r in range(m):
        a, n = starts[r], lengths[r]
        if n < HEADER_BYTES + CRC_BYTES or blob[a] != MAGIC_V2 or blob[a + 2] != 0:
            return False
        plen = n - HEADER_BYTES - CRC_BYTES
        if blob[a + 1] != plen:
            return False
        mid = blob[a + 7] | (np.int64(blob[a + 8]) << 8) | (np.int64(blob[a + 9]) << 16)
        if mid != msg_id:
            return False
        end = a + HEADER_BYTES + plen
        crc = x25_crc(blob, a + 1, end, crc_extra)
        if crc != (blob[end] | (np.int64(blob[end + 1]) << 8)):
            return False
        for i in range(size):
            payload[r, i] = blob[a + HEADER_BYTES + i] if i < plen else 0
        system_id[r] = blob[a + 5]
    return True


@njit(cache=True)
def _read_one(
    blob: np.ndarray,
    a: int,
    n: int,
    msg_id: int,
    crc_extra: int,
    payload: np.ndarray,
    row: int,
) -> int:
    """:func:`read_packets` of the packet at ``blob[a:a + n]`` into ``payload[row]``; its
    system id, or -1 if it is not a plain packet of ``msg_id``."""
    size = payload.shape[1]
    if n < HEADER_BYTES + CRC_BYTES or blob[a] != MAGIC_V2 or blob[a + 2] != 0:
        return -1
    plen = n - HEADER_BYTES - CRC_BYTES
    if blob[a + 1] != plen:
        return -1
    mid = blob[a + 7] | (np.int64(blob[a + 8]) << 8) | (np.int64(blob[a + 9]) << 16)
    if mid != msg_id:
        return -1
    end = a + HEADER_BYTES + plen
    crc = x25_crc(blob, a + 1, end, crc_extra)
    if crc != (blob[end] | (np.int64(blob[end + 1]) << 8)):
        return -1
    for i in range(size):
        payload[row, i] = blob[a + HEADER_BYTES + i] if i < plen else 0
    return int(blob[a + 5])


@njit(cache=True)
def read_pairs(
    blob: np.ndarray,
    lengths: np.ndarray,
    first_id: int,
    first_extra: int,
    second_id: int,
    second_extra: int,
    first_payload: np.ndarray,
    second_payload: np.ndarray,
    system_id: np.ndarray,
) -> bool:
    """:func:`read_packets` of M datagrams of two packets each (a broadcast instant).

    Parameters
    ----------
    blob : ndarray of uint8
        The packets back to back, datagram by datagram.
    lengths : ndarray of int64, shape (2 M,)
        Length of each packet [bytes].
    first_id, first_extra, second_id, second_extra : int
        Message id and CRC extra byte of each datagram's first and second packet.
    first_payload, second_payload : ndarray of uint8, shapes (M, P1), (M, P2)
        Set to: the payloads, zero-padded to full size.
    system_id : ndarray of int64, shape (M,)
        Set to: each datagram's system id.

    Returns
    -------
    bool
        Every packet is plain (as :func:`read_packets` checks) and of its type, and the
        two packets of each datagram have the same system id.
    """
    a = 0
    for m in range(first_payload.shape[0]):
        n1, n2 = lengths[2 * m], lengths[2 * m + 1]
        s1 = _read_one(blob, a, n1, first_id, first_extra, first_payload, m)
        s2 = _read_one(blob, a + n1, n2, second_id, second_extra, second_payload, m)
        if s1 < 0 or s1 != s2:
            return False
        system_id[m] = s1
        a += n1 + n2
    return True
