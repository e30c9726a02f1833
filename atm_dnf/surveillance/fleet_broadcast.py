"""One fleet broadcast instant decoded into arrays: the fast path of plain broadcasts.

Where it sits: :meth:`atm_dnf.surveillance.receiver.Receiver.decode_fleet` tries
this path for the datagrams of one broadcast instant of the fleet when no key
is set; anything it does not read exactly goes back to the general path
(pymavlink's ``decode``, :func:`~atm_dnf.surveillance.codec.interpret`,
:func:`~atm_dnf.surveillance.codec.merge_reports`), which gives the same numbers.

* :func:`unpack_plain` reads an unsigned MAVLink 2 ATTITUDE, ADSB_VEHICLE or
  GLOBAL_POSITION_INT packet with pymavlink's own tables (``crc_extra``,
  ``unpacker``, ``x25crc``) without building a message object;
* :func:`interpret_fleet` turns the packets of M datagrams, each an ATTITUDE
  and a position message of one sender, into one :class:`FleetBroadcast`
  (arrays of shape (M,) and (M, 3)), through the same field conversions as
  the general path (:func:`~atm_dnf.surveillance.codec.position_fields`);
* :func:`unpack_fleet` does both for a whole broadcast instant with the packets
  of each type read together as arrays (what the receiver calls; the two
  functions above are its reference).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import LocalFrame
from atm_dnf.state import FloatArray
from atm_dnf.surveillance import fields
from atm_dnf.surveillance.codec import (
    _NEED_POSITION,
    _NEED_VELOCITY,
    MAX_ABS_ANGLE_RAD,
    NedMap,
    position_fields,
)
from atm_dnf.surveillance.geodesy_kernel import fleet_adsb, fleet_gpi
from atm_dnf.surveillance.packet_arrays import PacketArrays, unpack_pairs


@dataclass(frozen=True)
class FleetBroadcast:
    """One broadcast instant of M fleet transmitters, decoded as arrays.

    What :func:`~atm_dnf.surveillance.codec.interpret` and
    :func:`~atm_dnf.surveillance.codec.merge_reports` make of datagrams that
    are each exactly an ATTITUDE and a position message of one system id, all
    well formed, as arrays (the same numbers): the fast path of the fleet's
    ordinary broadcasts.

    Attributes
    ----------
    system_id : ndarray of int, shape (M,)
    icao : ndarray of int, shape (M,)
        ICAO address of ADSB_VEHICLE, -1 for GLOBAL_POSITION_INT.
    t_position_s, t_attitude_s : ndarray, shape (M,)
        Measurement times [s] (ADSB_VEHICLE takes the ATTITUDE's).
    position_m, velocity_mps : ndarray, shape (M, 3)
        NED [m], [m/s].
    attitude_rad : ndarray, shape (M, 3)
        (bank, elevation, azimuth) [rad].
    """

    system_id: np.ndarray
    icao: np.ndarray
    t_position_s: FloatArray
    position_m: FloatArray
    velocity_mps: FloatArray
    t_attitude_s: FloatArray
    attitude_rad: FloatArray

    REPORTS_PER_DATAGRAM = 2


_ATTITUDE = common.MAVLink_attitude_message
_ADSB = common.MAVLink_adsb_vehicle_message
_GPI = common.MAVLink_global_position_int_message
_PLAIN_TYPES: dict[int, Any] = {cls.id: cls for cls in (_ATTITUDE, _ADSB, _GPI)}


def _wire_index(cls: Any, names: Sequence[str]) -> list[int]:
    """Positions of the fields ``names`` in a message's payload (wire) order."""
    return [cls.ordered_fieldnames.index(n) for n in names]


_ATT_T, _ATT_ROLL, _ATT_PITCH, _ATT_YAW = _wire_index(
    _ATTITUDE, ["time_boot_ms", "roll", "pitch", "yaw"]
)
_ADSB_COLUMNS = _wire_index(
    _ADSB, ["lat", "lon", "altitude", "heading", "hor_velocity", "ver_velocity", "flags"]
)
_ADSB_ICAO = _wire_index(_ADSB, ["ICAO_address"])[0]
_GPI_COLUMNS = _wire_index(_GPI, ["lat", "lon", "alt", "hdg", "vx", "vy", "vz", "time_boot_ms"])
_V2_UNSIGNED_OVERHEAD = 12  # header 10 + CRC 2 bytes


@dataclass(frozen=True)
class PlainPacket:
    """An unsigned MAVLink 2 packet of ATTITUDE, ADSB_VEHICLE or GLOBAL_POSITION_INT.

    Attributes
    ----------
    system_id, msg_id : int
    values : tuple
        The payload's fields in wire order (pymavlink's ``unpacker`` of the type).
    """

    system_id: int
    msg_id: int
    values: tuple[Any, ...]


def unpack_plain(packet: bytes) -> PlainPacket | None:
    """What pymavlink's ``decode`` reads from a plain packet, without building a message.

    The same steps with pymavlink's own tables (``crc_extra``, ``unpacker``,
    ``x25crc``): length, CRC with the type's extra byte, payload zero-padded
    to the unpacker's size (MAVLink 2 trims trailing zeros). None for
    anything else (signed, MAVLink 1, other types, bad length or CRC): the
    caller then decodes the packet with pymavlink.
    """
    if len(packet) < _V2_UNSIGNED_OVERHEAD or packet[0] != common.PROTOCOL_MARKER_V2:
        return None
    if packet[2] != 0 or packet[1] != len(packet) - _V2_UNSIGNED_OVERHEAD:
        return None
    msg_id = packet[7] | packet[8] << 8 | packet[9] << 16
    cls = _PLAIN_TYPES.get(msg_id)
    if cls is None:
        return None
    crc = common.x25crc(packet[1:-2] + bytes((cls.crc_extra,)))
    if crc.crc != packet[-2] | packet[-1] << 8:
        return None
    payload = packet[10:-2].ljust(cls.unpacker.size, b"\0")[: cls.unpacker.size]
    return PlainPacket(packet[5], msg_id, cls.unpacker.unpack(payload))


def interpret_fleet(
    batches: Sequence[Sequence[PlainPacket]], frame: LocalFrame | NedMap
) -> FleetBroadcast | None:
    """``interpret`` + ``merge_reports`` (codec) of plain fleet datagrams, as arrays.

    Returns None unless every batch is [ATTITUDE, position message] of one
    system id, every position message of one type, and nothing would be
    rejected as malformed; the caller then takes the general path.
    """
    m = len(batches)
    if m == 0:
        return None
    att_rows: list[tuple[float, float, float]] = []
    t_att: list[int] = []
    sysids: list[int] = []
    positions: list[tuple[Any, ...]] = []
    kind = batches[0][-1].msg_id if batches[0] else -1
    if kind not in (_ADSB.id, _GPI.id):
        return None
    for batch in batches:
        if len(batch) != 2:
            return None
        att, pos = batch
        if att.msg_id != _ATTITUDE.id or pos.msg_id != kind or pos.system_id != att.system_id:
            return None
        v = att.values
        angles = (v[_ATT_ROLL], v[_ATT_PITCH], v[_ATT_YAW])
        if not all(math.isfinite(a) and abs(a) <= MAX_ABS_ANGLE_RAD for a in angles):
            return None
        att_rows.append(angles)
        t_att.append(v[_ATT_T])
        sysids.append(att.system_id)
        positions.append(pos.values)
    is_adsb = kind == _ADSB.id
    columns = operator.itemgetter(*(_ADSB_COLUMNS if is_adsb else _GPI_COLUMNS))
    return _fleet_broadcast(
        np.array([columns(v) for v in positions], dtype=np.int64),
        is_adsb,
        frame,
        system_id=np.array(sysids, dtype=np.int64),
        icao=np.array([v[_ADSB_ICAO] for v in positions], dtype=np.int64) if is_adsb else None,
        t_attitude_ms=np.array(t_att, dtype=np.int64),
        attitude_rad=np.array(att_rows, dtype=float),
    )


def _fleet_broadcast(
    table: np.ndarray,
    is_adsb: bool,
    frame: LocalFrame | NedMap,
    *,
    system_id: np.ndarray,
    icao: np.ndarray | None,
    t_attitude_ms: np.ndarray,
    attitude_rad: FloatArray,
) -> FleetBroadcast | None:
    """The FleetBroadcast of M checked (ATTITUDE, position) pairs, or None if a position
    message would be rejected.

    Parameters
    ----------
    table : ndarray of int64, shape (M, 7) for ADSB_VEHICLE or (M, 8) for GLOBAL_POSITION_INT
        The position messages' raw fields, in :func:`position_fields`' column order.
    is_adsb : bool
        Which of the two the table holds.
    system_id, icao : ndarray of int64, shape (M,)
        Senders; ``icao`` None for GLOBAL_POSITION_INT (then -1).
    t_attitude_ms : ndarray of int64, shape (M,)
        ATTITUDE ``time_boot_ms``.
    attitude_rad : ndarray, shape (M, 3)
        Roll, pitch, yaw.
    """
    empty_a, empty_g = np.zeros((0, 7), dtype=np.int64), np.zeros((0, 8), dtype=np.int64)
    pf = (
        position_fields(table, empty_g, frame)
        if is_adsb
        else position_fields(empty_a, table, frame)
    )
    if not pf.ok.all():
        return None
    t_attitude = t_attitude_ms / fields.MS_PER_S
    return FleetBroadcast(
        system_id=system_id,
        icao=icao if icao is not None else np.full(len(table), -1, dtype=np.int64),
        t_position_s=t_attitude if is_adsb else pf.t_gpi_s,
        position_m=pf.position_m,
        velocity_mps=pf.velocity_mps,
        t_attitude_s=t_attitude,
        attitude_rad=attitude_rad,
    )


_ATTITUDE_ARRAYS = PacketArrays(_ATTITUDE)
_POSITION_ARRAYS = {cls.id: PacketArrays(cls) for cls in (_ADSB, _GPI)}
_ADSB_NAMES = ("lat", "lon", "altitude", "heading", "hor_velocity", "ver_velocity", "flags")
_GPI_NAMES = ("lat", "lon", "alt", "hdg", "vx", "vy", "vz", "time_boot_ms")


def unpack_fleet(
    packets: Sequence[Sequence[bytes]], frame: LocalFrame | NedMap
) -> FleetBroadcast | None:
    """:func:`unpack_plain` of every packet, then :func:`interpret_fleet`, as arrays.

    The packets are checked and read in one compiled call
    (:func:`~atm_dnf.surveillance.packet_arrays.unpack_pairs`: the checks of
    :func:`unpack_plain`, pymavlink's payload layout) and their fields converted in
    another (:mod:`~atm_dnf.surveillance.geodesy_kernel`); the same result as the two
    functions (tested), or None where they would give None.

    Parameters
    ----------
    packets : sequence of sequences of bytes
        The packets of M datagrams.
    frame : LocalFrame or NedMap
        Scenario NED frame.
    """
    m = len(packets)
    if m == 0 or any(len(d) != 2 for d in packets):
        return None
    first = packets[0][1]
    kind = first[7] | first[8] << 8 | first[9] << 16 if len(first) >= 10 else -1
    position_arrays = _POSITION_ARRAYS.get(kind)
    if position_arrays is None:
        return None
    pairs = unpack_pairs(_ATTITUDE_ARRAYS, position_arrays, packets)
    if pairs is None:
        return None
    att_payloads, pos_payloads, system_id = pairs
    # one compiled pass (geodesy_kernel.fleet_*: the operations of position_fields, row by
    # row) and the frame rotation
    maps = frame if isinstance(frame, NedMap) else NedMap(frame)
    angles, t_attitude = np.empty((m, 3)), np.empty(m)
    offset, down, velocity = np.empty((m, 3)), np.empty(m), np.empty((m, 3))
    is_adsb = kind == _ADSB.id
    icao = np.full(m, -1, dtype=np.int64)
    t_position = t_attitude if is_adsb else np.empty(m)
    if is_adsb:
        ok = fleet_adsb(
            att_payloads,
            pos_payloads,
            maps.origin,
            maps.h0_m,
            MAX_ABS_ANGLE_RAD,
            _NEED_POSITION,
            common.ADSB_FLAGS_VALID_HEADING,
            _NEED_VELOCITY,
            common.ADSB_FLAGS_VERTICAL_VELOCITY_VALID,
            angles,
            t_attitude,
            offset,
            down,
            velocity,
            icao,
        )
    else:
        ok = fleet_gpi(
            att_payloads,
            pos_payloads,
            maps.origin,
            maps.h0_m,
            MAX_ABS_ANGLE_RAD,
            angles,
            t_attitude,
            offset,
            down,
            velocity,
            t_position,
        )
    if not ok:
        return None
    position = maps.rotate(offset)
    position[:, 2] = down
    return FleetBroadcast(
        system_id=system_id,
        icao=icao,
        t_position_s=t_position,
        position_m=position,
        velocity_mps=velocity,
        t_attitude_s=t_attitude,
        attitude_rad=angles,
    )
