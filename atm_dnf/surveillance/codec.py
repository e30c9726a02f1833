"""Aircraft state <-> MAVLink 2 bytes (pymavlink's ``common`` dialect, used directly).

Where it sits: :class:`Broadcaster` turns the states of a group of aircraft
into one datagram each (ATTITUDE followed by ADSB_VEHICLE, or by
GLOBAL_POSITION_INT); :func:`interpret` turns the messages a receiver accepted
back into :class:`Report` objects in the scenario's NED frame, and
:func:`merge_reports` combines the reports of one datagram into the
:class:`StateUpdate` that a track store applies. Field conversions are the
tested functions of :mod:`atm_dnf.surveillance.fields`; frames are
:class:`atm_dnf.geodesy.LocalFrame`.

What the messages carry:

* ADSB_VEHICLE (default): ICAO address, callsign, lat/lon [degE7], geometric
  altitude [mm], course over ground [cdeg], horizontal speed [cm/s, uint16],
  vertical speed [cm/s, int16, positive UP], flags (valid coords, altitude,
  heading, velocity, vertical velocity, callsign; SIMULATED). It has no time
  stamp: the measurement time comes from the ATTITUDE of the same datagram.
* GLOBAL_POSITION_INT (option): time_boot_ms, lat/lon, altitude MSL and above
  the scenario origin [mm], vx/vy/vz [cm/s, int16, NED so vz positive DOWN],
  heading [cdeg].
* ATTITUDE (always): time_boot_ms, roll/pitch/yaw = the state's (bank,
  elevation, azimuth) [rad, float32]; rollspeed, pitchspeed, yawspeed = the
  body rates (p, q, r) the flight model gives (``FleetState.body_rates()``)
  [rad/s, float32], as MAVLink defines them. The kinematic model's angles are
  a 3-2-1 (yaw, pitch, roll) body attitude (psi = azimuth, theta = elevation,
  phi = bank: the forward axis is J of eq. (1)) and its p, q, r are the
  kinematic relation applied to its Euler-angle rates omega, so angles and
  rates agree. JSBSim's angles are bank, flight-path angle and course (the
  direction of the velocity, which is what the planner uses: pitch and
  heading differ from them by the angles of attack and sideslip) while its
  rates are the airframe's body rates (``velocities/p-rad_sec`` ...):
  rollspeed is not the rate of the sent roll in a climbing turn. A state
  without body rates (an intruder's claimed state, a hand-built FleetState)
  sends the rates of its sent angles instead, the backward difference between
  a transmitter's consecutive broadcasts (angle differences wrapped to
  (-pi, pi]; 0 at its first broadcast).

``time_boot_ms`` is the simulated time since the start of the run: every
aircraft "boots" at t = 0 (a common GNSS time base), so a receiver can age
a report exactly to 1 ms.

Quantisation bound of a decoded position (half an LSB of each field, exact
geodesy): north 0.56 cm, east 0.56 cm * cos(lat0), down 0.5 mm; velocity
components 0.5 cm/s each, plus 0.005 deg of course on the horizontal part for
ADSB_VEHICLE. :func:`position_quantisation_bound_m` gives the number.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import WGS84_A_M, WGS84_E2, LocalFrame, geodetic_to_ecef
from atm_dnf.state import FloatArray
from atm_dnf.surveillance import fields
from atm_dnf.surveillance.geodesy_kernel import (
    adsb_fields,
    adsb_velocity,
    decoded_fields,
    gpi_fields,
    ground_speed,
    inverse_next,
    inverse_residual,
    inverse_start,
    inverse_step,
)
from atm_dnf.surveillance.packet_arrays import PacketArrays
from atm_dnf.surveillance.payload_kernel import fill_adsb, fill_attitude, fill_gpi
from atm_dnf.surveillance.signing import (
    DEFAULT_EPOCH_UNIX_S,
    MALFORMED,
    Rejection,
    SecureMAVLink,
    packet_signature_fields,
    signing_timestamp,
)

ADSB_VEHICLE = "ADSB_VEHICLE"
GLOBAL_POSITION_INT = "GLOBAL_POSITION_INT"
ATTITUDE = "ATTITUDE"
POSITION_MESSAGES = (ADSB_VEHICLE, GLOBAL_POSITION_INT)

COMPONENT_ID = common.MAV_COMP_ID_AUTOPILOT1
ADSB_FLAGS = (
    common.ADSB_FLAGS_VALID_COORDS
    | common.ADSB_FLAGS_VALID_ALTITUDE
    | common.ADSB_FLAGS_VALID_HEADING
    | common.ADSB_FLAGS_VALID_VELOCITY
    | common.ADSB_FLAGS_VALID_CALLSIGN
    | common.ADSB_FLAGS_SIMULATED
    | common.ADSB_FLAGS_VERTICAL_VELOCITY_VALID
)
_NEED_POSITION = common.ADSB_FLAGS_VALID_COORDS | common.ADSB_FLAGS_VALID_ALTITUDE
_NEED_VELOCITY = common.ADSB_FLAGS_VALID_VELOCITY | common.ADSB_FLAGS_VALID_HEADING
MAX_ABS_ANGLE_RAD = 10.0  # [rad] larger decoded ATTITUDE angles are garbage


def position_quantisation_bound_m(lat0_deg: float) -> FloatArray:
    """Worst-case |error| of a decoded position per NED axis [m], shape (3,).

    Half an LSB of lat/lon (5e-8 deg) on the WGS-84 meridian and prime-vertical
    radii at ``lat0_deg``, and half a millimetre of altitude.
    """
    s = np.sin(np.radians(lat0_deg))
    w = np.sqrt(1.0 - WGS84_E2 * s * s)
    meridian = WGS84_A_M * (1.0 - WGS84_E2) / w**3  # [m / rad]
    prime = WGS84_A_M / w  # [m / rad]
    half_lsb_rad = np.radians(0.5 / fields.DEGE7_PER_DEG)
    return np.array(
        [meridian * half_lsb_rad, prime * np.cos(np.radians(lat0_deg)) * half_lsb_rad, 0.5e-3]
    )


INVERSE_TOL_M = 1e-6  # [m] residual of the inverse: far below the 5.5 mm half-LSB
INVERSE_MAX_STEPS = 8


class NedMap:
    """:meth:`LocalFrame.geodetic_to_ned` with the frame's rotation and origin computed once.

    The same operations on the same values as the frame's own method (so the
    same bits, tested), without recomputing the ECEF origin and the rotation at
    every call: the encoder calls it three times per broadcast, the decoder once.

    Parameters
    ----------
    frame : LocalFrame
        Scenario NED frame.
    """

    def __init__(self, frame: LocalFrame) -> None:
        self.frame = frame
        self.h0_m = frame.h0_m
        self._rotation_t = frame._rotation().T
        self.origin = frame._origin_ecef()  # [m] ECEF, shape (3,)

    def geodetic_to_ned(
        self, lat_deg: FloatArray, lon_deg: FloatArray, h_m: FloatArray
    ) -> FloatArray:
        """Geodetic [deg, deg, m], shape (M,) each -> local NED [m], shape (M, 3)."""
        h = np.asarray(h_m, dtype=float)
        ned = self.ecef_to_ned(geodetic_to_ecef(lat_deg, lon_deg, np.zeros_like(h)))
        ned[..., 2] = -(h - self.h0_m)
        return ned

    def fields_to_ned(
        self, lat_e7: np.ndarray, lon_e7: np.ndarray, alt_mm: np.ndarray
    ) -> FloatArray:
        """:meth:`geodetic_to_ned` of decoded lat, lon [degE7] and altitude [mm] fields,
        shape (M,) each -> NED [m], shape (M, 3): one compiled pass and the rotation
        (the same bits as ``geodetic_to_ned(dege7_to_deg(lat), ..., mm_to_m(alt))``)."""
        m = len(lat_e7)
        offset, down = np.empty((m, 3)), np.empty(m)
        decoded_fields(lat_e7, lon_e7, alt_mm, self.origin, self.h0_m, offset, down)
        ned = self.rotate(offset)
        ned[:, 2] = down
        return ned

    def ecef_to_ned(self, ecef_m: FloatArray) -> FloatArray:
        """ECEF [m], shape (M, 3) -> the frame's tangent-plane (north, east, down) [m]
        (down along the plane's normal, before :meth:`geodetic_to_ned` replaces it)."""
        return self.rotate(ecef_m - self.origin)

    def rotate(self, offset_m: FloatArray) -> FloatArray:
        """ECEF offsets from the origin [m], shape (M, 3) -> tangent-plane NED [m] (numpy's
        matrix product: its bits)."""
        ned: FloatArray = offset_m @ self._rotation_t
        return ned


def ned_to_geodetic(
    frame: LocalFrame, ned_m: FloatArray, to_ned: NedMap | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Inverse of ``frame.geodetic_to_ned`` (the decoder's map) to ``INVERSE_TOL_M``.

    Fixed-point steps on the forward map with the local meridian and
    prime-vertical radii as the Jacobian; the step contracts by about
    distance / earth radius, so 3 forward evaluations suffice within 10 km
    (``LocalFrame.ned_to_geodetic`` solves the same problem to 1e-9 m, which
    often takes its 10 iterations: the cost of every broadcast). Falls back
    to ``frame.ned_to_geodetic`` if the steps have not converged.

    The forward map is written out here (the operations of
    :func:`atm_dnf.geodesy.geodetic_to_ecef` at zero height and of
    :meth:`NedMap.geodetic_to_ned`, so the same bits) to share sin(lat),
    cos(lat) and the radius term with the next step's Jacobian, which needs
    them at the same latitudes.

    Parameters
    ----------
    ned_m : ndarray, shape (M, 3)
        NED positions [m].
    to_ned : NedMap, optional
        The forward map of ``frame`` with its constants (built if not given).

    Returns
    -------
    lat_deg, lon_deg, h_m : ndarray, shape (M,)
    """
    maps = to_ned or NedMap(frame)
    ned = np.ascontiguousarray(ned_m, dtype=float)
    m = len(ned)
    h = frame.h0_m - ned[:, 2]
    lat, lon, res = np.empty(m), np.empty(m), np.empty((m, 2))
    w, n_cos, offset = np.empty(m), np.empty(m), np.empty((m, 3))
    # compiled passes (geodesy_kernel); w ** 3 and the rotation stay numpy's (their bits)
    inverse_start(ned, frame.lat0_deg, frame.lon0_deg, lat, lon, res, w, n_cos)
    inverse_step(res, w**3, n_cos, maps.origin, lat, lon, w, offset)
    for step in range(INVERSE_MAX_STEPS):
        mapped = maps.rotate(offset)
        if step == INVERSE_MAX_STEPS - 1:  # no step left: converged now, or never
            if inverse_residual(ned, mapped, res, INVERSE_TOL_M):
                return lat, lon, h
            break
        origin = maps.origin
        if inverse_next(ned, mapped, INVERSE_TOL_M, res, w**3, n_cos, origin, lat, lon, w, offset):
            return lat, lon, h
    return frame.ned_to_geodetic(ned)


@dataclass(frozen=True)
class Identity:
    """Who transmits: MAVLink system id, ICAO address, callsign."""

    system_id: int
    icao: int
    callsign: bytes

    @staticmethod
    def for_aircraft(system_id: int, name: str) -> Identity:
        """The identity of a fleet aircraft (ICAO derived from its system id)."""
        return Identity(system_id, fields.icao_address(system_id), fields.callsign_field(name))


@dataclass(frozen=True)
class Datagram:
    """One broadcast of one transmitter: the packets in order, and field saturation.

    Attributes
    ----------
    system_id : int
        Transmitter's system id.
    packets : tuple of bytes
        Raw MAVLink 2 packets (ATTITUDE first, then the position message).
    saturated : bool
        Some velocity/position field was clipped to its range.
    """

    system_id: int
    packets: tuple[bytes, ...]
    saturated: bool

    @property
    def data(self) -> bytes:
        """The datagram payload: the packets back to back."""
        return b"".join(self.packets)


class Broadcaster:
    """Encodes the states of a group of transmitters (the fleet, or an intruder).

    Parameters
    ----------
    identities : sequence of Identity
        One per transmitter, in the order of the state arrays.
    frame : LocalFrame
        Scenario NED frame.
    message : str
        ``"ADSB_VEHICLE"`` or ``"GLOBAL_POSITION_INT"`` (each with ATTITUDE).
    key : bytes or None
        Signing key; None sends unsigned packets.
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s] (signing timestamps).
    timestamp_offset_s : float
        Added to the signing clock [s] (an intruder forging future timestamps).
    """

    def __init__(
        self,
        identities: Sequence[Identity],
        frame: LocalFrame,
        message: str = ADSB_VEHICLE,
        *,
        key: bytes | None = None,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
        timestamp_offset_s: float = 0.0,
    ) -> None:
        if message not in POSITION_MESSAGES:
            raise ValueError(f"message: expected one of {POSITION_MESSAGES}, got {message!r}")
        self.identities = tuple(identities)
        self.frame = frame
        self.message = message
        self.epoch_unix_s = epoch_unix_s
        self.timestamp_offset_s = timestamp_offset_s
        self._to_ned = NedMap(frame)
        self._links = [
            SecureMAVLink(ident.system_id, COMPONENT_ID, key=key, sign_outgoing=key is not None)
            for ident in self.identities
        ]
        # per transmitter: time [s] (NaN: none yet) and (bank, elevation, azimuth) [rad] of
        # its previous broadcast
        self._previous_t_s = np.full(len(self.identities), math.nan)
        self._previous_attitude = np.zeros((len(self.identities), 3))
        # unsigned packets are packed as arrays (the same bytes); False: every packet through
        # pymavlink's message objects (the reference; signed packets always are)
        self.packs_as_arrays = key is None
        self._icao = np.array([ident.icao for ident in self.identities], dtype=np.int64)
        self._callsigns = np.array([ident.callsign for ident in self.identities], dtype="S9")
        self._attitude_arrays = PacketArrays(common.MAVLink_attitude_message)
        self._position_arrays = PacketArrays(
            common.MAVLink_adsb_vehicle_message if message == ADSB_VEHICLE else _GPI_MSG
        )
        self._position_template = self._payload_template()

    def attitude_rates(self, k: int, t_s: float, attitude: Sequence[float]) -> tuple[float, ...]:
        """Rates of transmitter ``k``'s angles since its previous broadcast [rad/s], shape (3,).

        Backward difference, each angle difference wrapped to (-pi, pi]; 0 at the first
        broadcast (or a repeated time). Records this broadcast for the next one.
        """
        now = (float(attitude[0]), float(attitude[1]), float(attitude[2]))
        t_previous = float(self._previous_t_s[k])
        previous = tuple(self._previous_attitude[k].tolist())
        self._previous_t_s[k] = t_s
        self._previous_attitude[k] = now
        if math.isnan(t_previous) or t_s <= t_previous:
            return (0.0, 0.0, 0.0)
        dt = t_s - t_previous
        return tuple(
            math.remainder(a - b, 2.0 * math.pi) / dt for a, b in zip(now, previous, strict=True)
        )

    def encode(
        self,
        t_s: float,
        index: Sequence[int],
        position_m: FloatArray,
        velocity_mps: FloatArray,
        attitude_rad: FloatArray,
        body_rates_radps: FloatArray | None = None,
    ) -> list[Datagram]:
        """One datagram per transmitter in ``index``.

        Parameters
        ----------
        t_s : float
            Simulated time of the state [s].
        index : sequence of int, length M
            Which transmitters (rows of ``identities``) send.
        position_m : ndarray, shape (M, 3)
            Positions, NED [m].
        velocity_mps : ndarray, shape (M, 3)
            Velocities, NED [m/s].
        attitude_rad : ndarray, shape (M, 3)
            (bank, elevation, azimuth) of the body [rad].
        body_rates_radps : ndarray, shape (M, 3), optional
            Body rates (p, q, r) from the flight model [rad/s], sent as ATTITUDE's
            rollspeed, pitchspeed, yawspeed; without them each transmitter sends
            the rates of its sent angles since its previous broadcast
            (:meth:`attitude_rates`).
        """
        m = len(index)
        if m == 0:
            return []
        pos = np.asarray(position_m, dtype=float)
        lat, lon, alt = ned_to_geodetic(self.frame, pos, self._to_ned)
        v = np.ascontiguousarray(velocity_mps, dtype=float)
        adsb = self.message == ADSB_VEHICLE
        att = np.asarray(attitude_rad, dtype=float)
        t_ms = fields.s_to_ms_u32_scalar(t_s)
        ts = signing_timestamp(t_s + self.timestamp_offset_s, self.epoch_unix_s)
        rows = np.asarray(index, dtype=np.int64)
        # every saturating field quantised in one compiled pass (geodesy_kernel: the
        # quantisers of fields, element by element); the course's arctan2 is numpy's
        sat = np.empty(m, dtype=bool)
        # every field of the position message by name (pymavlink's), one value or one per row
        columns: dict[str, Any]
        if adsb:
            speed = np.empty(m)  # [m/s] ADSB_VEHICLE's hor_velocity
            ground_speed(v, speed)
            course = np.where(speed > 0.0, np.arctan2(v[:, 1], v[:, 0]), att[:, 2])
            q = np.empty((m, 6), dtype=np.int64)
            adsb_fields(lat, lon, alt, v, speed, course, q, sat)
            columns = {
                "ICAO_address": self._icao[rows],
                "lat": q[:, 0],
                "lon": q[:, 1],
                "altitude_type": common.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                "altitude": q[:, 2],
                "heading": q[:, 3],
                "hor_velocity": q[:, 4],
                "ver_velocity": q[:, 5],
                "callsign": self._callsigns[rows],
                "emitter_type": common.ADSB_EMITTER_TYPE_UAV,
                "tslc": 0,
                "flags": ADSB_FLAGS,
                "squawk": 0,
            }
        else:
            q = np.empty((m, 8), dtype=np.int64)
            gpi_fields(lat, lon, alt, np.ascontiguousarray(pos), v, att[:, 2].copy(), q, sat)
            columns = {
                "time_boot_ms": t_ms,
                "lat": q[:, 0],
                "lon": q[:, 1],
                "alt": q[:, 2],
                "relative_alt": q[:, 3],
                "vx": q[:, 4],
                "vy": q[:, 5],
                "vz": q[:, 6],
                "hdg": q[:, 7],
            }
        if body_rates_radps is None:
            r = np.array(
                [self.attitude_rates(k, t_s, a) for k, a in zip(index, att.tolist(), strict=True)],
                dtype=float,
            ).reshape(m, 3)
        else:
            r = np.asarray(body_rates_radps, dtype=float).reshape(m, 3)
            self._previous_t_s[rows] = t_s
            self._previous_attitude[rows] = att
        saturated = sat.tolist()
        if self.packs_as_arrays:
            packed = self._pack_arrays(index, t_ms, att, r, q)
            if packed is not None:
                return [
                    Datagram(self.identities[k].system_id, pair, flag)
                    for k, pair, flag in zip(index, packed, saturated, strict=True)
                ]
        # pymavlink's message objects, one per packet (signed, or values it must refuse)
        position_msg = common.MAVLink_adsb_vehicle_message if adsb else _GPI_MSG
        out: list[Datagram] = []
        angles, rates = att.tolist(), r.tolist()
        # the constructor's arguments of every row (plain Python values: numpy's pack slowly)
        by_name = {
            n: c.tolist() if isinstance(c, np.ndarray) else [c] * m for n, c in columns.items()
        }
        if adsb:
            by_name["callsign"] = [self.identities[k].callsign for k in index]
        position_args = list(zip(*(by_name[n] for n in position_msg.fieldnames), strict=True))
        for row, k in enumerate(index):
            link = self._links[k]
            if link.signing.sign_outgoing:
                link.signing.timestamp = max(link.signing.timestamp, ts)
            roll, pitch, yaw = angles[row]
            p, q, r_ = rates[row]
            att_msg = common.MAVLink_attitude_message(t_ms, roll, pitch, yaw, p, q, r_)
            pos_msg = position_msg(*position_args[row])
            out.append(
                Datagram(
                    self.identities[k].system_id,
                    (link.pack(att_msg), link.pack(pos_msg)),
                    saturated[row],
                )
            )
        return out

    def _payload_template(self) -> np.ndarray | None:
        """Position payloads of every transmitter with the fields that never change
        (identity, flags, types) set and the rest 0, shape (N,); None if some value
        would not pack (then every packet goes through pymavlink)."""
        n = len(self.identities)
        zeros = np.zeros(n, dtype=np.int64)
        columns: dict[str, Any] = dict.fromkeys(self._position_arrays.dtype.names or (), zeros)
        if self.message == ADSB_VEHICLE:
            columns.update(
                ICAO_address=self._icao,
                altitude_type=common.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                callsign=self._callsigns,
                emitter_type=common.ADSB_EMITTER_TYPE_UAV,
                tslc=0,
                flags=ADSB_FLAGS,
                squawk=0,
            )
        return self._position_arrays.payloads(columns, n)

    def _pack_arrays(
        self,
        index: Sequence[int],
        t_ms: int,
        attitude: FloatArray,
        rates: FloatArray,
        position_fields: np.ndarray,
    ) -> list[tuple[bytes, bytes]] | None:
        """(ATTITUDE, position) packets of every transmitter in ``index``, unsigned, packed as
        arrays (:mod:`atm_dnf.surveillance.packet_arrays`: pymavlink's bytes, the payloads
        filled by :mod:`~atm_dnf.surveillance.payload_kernel`); advances each one's
        sequence number by 2. None (nothing advanced) if struct would refuse a value.

        ``attitude``, ``rates``: (M, 3) [rad], [rad/s]; ``position_fields``: the quantised
        fields of the position message, (M, 6) for ADSB_VEHICLE, (M, 8) otherwise."""
        template = self._position_template
        if template is None:
            return None
        m = len(index)
        att_rec = np.zeros(m, dtype=self._attitude_arrays.dtype)
        if not fill_attitude(
            att_rec, t_ms, np.ascontiguousarray(attitude), np.ascontiguousarray(rates)
        ):
            return None
        pos_rec = template[np.asarray(index, dtype=np.int64)]
        if self.message == ADSB_VEHICLE:
            fill_adsb(pos_rec, position_fields)
        else:
            fill_gpi(pos_rec, t_ms, position_fields)
        links = [self._links[k] for k in index]
        seq = np.array([link.seq for link in links], dtype=np.int64)
        sysid = np.array([self.identities[k].system_id for k in index], dtype=np.int64)
        att = self._attitude_arrays.frame(att_rec, seq, sysid, COMPONENT_ID)
        pos = self._position_arrays.frame(pos_rec, (seq + 1) % 256, sysid, COMPONENT_ID)
        for link, s in zip(links, seq.tolist(), strict=True):
            link.seq = (s + 2) % 256
        return list(zip(att, pos, strict=True))


_GPI_MSG = common.MAVLink_global_position_int_message


@dataclass(frozen=True)
class Report:
    """What one accepted message says, in SI units and the scenario frame.

    Attributes
    ----------
    system_id, component_id : int
        Header identity of the packet.
    kind : str
        Message type name.
    signature : tuple (stream, timestamp) or None
        ``((link_id, system_id, component_id), timestamp)`` of a signed packet.
    t_meas_s : float or None
        Measurement time from ``time_boot_ms`` [s] (None for ADSB_VEHICLE).
    position_m, velocity_mps : ndarray, shape (3,), or None
        NED position [m] and velocity [m/s] (position messages).
    attitude_rad : ndarray, shape (3,), or None
        (bank, elevation, azimuth) [rad] (ATTITUDE).
    icao : int or None
        ICAO address (ADSB_VEHICLE).
    """

    system_id: int
    component_id: int
    kind: str
    signature: tuple[tuple[int, int, int], int] | None
    t_meas_s: float | None = None
    position_m: FloatArray | None = None
    velocity_mps: FloatArray | None = None
    attitude_rad: FloatArray | None = None
    icao: int | None = None


def _signature_of(msg: Any) -> tuple[tuple[int, int, int], int] | None:
    fields_ = packet_signature_fields(msg.get_msgbuf())
    if fields_ is None:
        return None
    link_id, ts = fields_
    return (link_id, msg.get_srcSystem(), msg.get_srcComponent()), ts


def interpret(
    batches: Sequence[Sequence[Any]], frame: LocalFrame | NedMap
) -> tuple[list[list[Report]], list[list[Rejection]]]:
    """Turn accepted pymavlink messages into Reports (vectorised over all of them).

    Parameters
    ----------
    batches : sequence of sequences of pymavlink messages
        Usually one batch per datagram.
    frame : LocalFrame or NedMap
        Scenario NED frame (or its map with the constants computed once).

    Returns
    -------
    reports, rejections : list (per batch) of lists
        Reports keep the message order. Messages of other types are ignored;
        position or attitude messages with impossible values (lat beyond 90
        deg, heading beyond 359.99 deg, non-finite or huge angles, missing
        position validity flags) are rejected as ``malformed``.
    """
    slots: list[list[Report | None]] = [[] for _ in batches]
    rejections: list[list[Rejection]] = [[] for _ in batches]
    adsb: list[tuple[int, int, Any]] = []  # (batch, slot, msg)
    gpi: list[tuple[int, int, Any]] = []
    for b, batch in enumerate(batches):
        for msg in batch:
            kind = msg.get_type()
            if kind == ATTITUDE:
                angles = (msg.roll, msg.pitch, msg.yaw)
                if all(math.isfinite(a) and abs(a) <= MAX_ABS_ANGLE_RAD for a in angles):
                    slots[b].append(
                        Report(
                            msg.get_srcSystem(),
                            msg.get_srcComponent(),
                            kind,
                            _signature_of(msg),
                            t_meas_s=msg.time_boot_ms / fields.MS_PER_S,
                            attitude_rad=np.array(angles, dtype=float),
                        )
                    )
                else:
                    rejections[b].append(
                        Rejection(MALFORMED, "ATTITUDE angle", msg.get_srcSystem())
                    )
            elif kind == ADSB_VEHICLE:
                adsb.append((b, len(slots[b]), msg))
                slots[b].append(None)
            elif kind == GLOBAL_POSITION_INT:
                gpi.append((b, len(slots[b]), msg))
                slots[b].append(None)
    positions = _position_reports(adsb, gpi, frame)
    for (b, slot, msg), report in zip([*adsb, *gpi], positions, strict=True):
        if report is None:
            rejections[b].append(
                Rejection(MALFORMED, f"{msg.get_type()} fields", msg.get_srcSystem())
            )
        slots[b][slot] = report
    return [[r for r in batch if r is not None] for batch in slots], rejections


@dataclass(frozen=True)
class PositionFields:
    """Decoded position messages as arrays (ADSB_VEHICLE rows first), M = rows.

    ``ok`` (M,) bool: physically possible and flagged valid; ``position_m``,
    ``velocity_mps`` (M, 3) NED; ``t_gpi_s`` (G,) measurement times of the
    GLOBAL_POSITION_INT rows [s].
    """

    ok: np.ndarray
    position_m: FloatArray
    velocity_mps: FloatArray
    t_gpi_s: FloatArray


def position_fields(a: np.ndarray, g: np.ndarray, frame: LocalFrame | NedMap) -> PositionFields:
    """Decoded position fields as SI arrays (vectorised).

    Parameters
    ----------
    a : ndarray of int, shape (A, 7)
        ADSB_VEHICLE ``lat, lon, altitude, heading, hor_velocity, ver_velocity, flags``.
    g : ndarray of int, shape (G, 8)
        GLOBAL_POSITION_INT ``lat, lon, alt, hdg, vx, vy, vz, time_boot_ms``.
    """
    n_a, n_g = len(a), len(g)
    # one message type only (a fleet broadcast instant): its columns, without joining
    both = a if n_g == 0 else g if n_a == 0 else np.concatenate([a[:, :3], g[:, :3]])
    lat, lon, alt = both[:, 0], both[:, 1], both[:, 2]
    flags = a[:, 6]
    ok_a = ((flags & _NEED_POSITION) == _NEED_POSITION) & (
        ((flags & common.ADSB_FLAGS_VALID_HEADING) == 0) | fields.cdeg_valid(a[:, 3])
    )
    ok_g = (g[:, 3] == fields.UINT16_MAX) | fields.cdeg_valid(g[:, 3])
    ok_type = ok_a if n_g == 0 else ok_g if n_a == 0 else np.concatenate([ok_a, ok_g])
    ok = ok_type & fields.dege7_valid(lat, lon)
    maps = frame if isinstance(frame, NedMap) else NedMap(frame)
    ned = maps.fields_to_ned(lat, lon, alt)  # compiled (geodesy_kernel), the same bits
    vel = np.empty((n_a + n_g, 3))
    adsb_velocity(
        a[:, 3],
        a[:, 4],
        a[:, 5],
        flags,
        ok_a,
        _NEED_VELOCITY,
        common.ADSB_FLAGS_VERTICAL_VELOCITY_VALID,
        vel[:n_a],
    )
    vel[n_a:] = g[:, 4:7] / fields.CMPS_PER_MPS  # vx, vy, vz [cm/s], NED like the frame
    return PositionFields(ok, ned, vel, fields.ms_to_s(g[:, 7]))


def _position_reports(
    adsb: list[tuple[int, int, Any]], gpi: list[tuple[int, int, Any]], frame: LocalFrame | NedMap
) -> list[Report | None]:
    """Reports of the ADSB_VEHICLE then GLOBAL_POSITION_INT messages (None = malformed)."""
    n_a, n_g = len(adsb), len(gpi)
    if n_a + n_g == 0:
        return []
    a = np.array(
        [
            (m.lat, m.lon, m.altitude, m.heading, m.hor_velocity, m.ver_velocity, m.flags)
            for _, _, m in adsb
        ],
        dtype=np.int64,
    ).reshape(n_a, 7)
    g = np.array(
        [(m.lat, m.lon, m.alt, m.hdg, m.vx, m.vy, m.vz, m.time_boot_ms) for _, _, m in gpi],
        dtype=np.int64,
    ).reshape(n_g, 8)
    pf = position_fields(a, g, frame)
    out: list[Report | None] = []
    for k, (_, _, msg) in enumerate([*adsb, *gpi]):
        if not pf.ok[k]:
            out.append(None)
            continue
        is_adsb = k < n_a
        out.append(
            Report(
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                msg.get_type(),
                _signature_of(msg),
                t_meas_s=None if is_adsb else float(pf.t_gpi_s[k - n_a]),
                position_m=pf.position_m[k],
                velocity_mps=pf.velocity_mps[k],
                icao=int(msg.ICAO_address) if is_adsb else None,
            )
        )
    return out


@dataclass(frozen=True)
class StateUpdate:
    """Everything one datagram told a receiver about one transmitter.

    ``t_position_s`` is the measurement time of the position report (from its
    own ``time_boot_ms``, else from the ATTITUDE of the same datagram, else
    the reception time); ``t_attitude_s`` that of the attitude.
    """

    system_id: int
    t_position_s: float | None
    position_m: FloatArray | None
    velocity_mps: FloatArray | None
    t_attitude_s: float | None
    attitude_rad: FloatArray | None
    icao: int | None


def merge_reports(reports: Sequence[Report], t_receive_s: float) -> list[StateUpdate]:
    """Combine the accepted reports of one datagram into one update per system id."""
    by_id: dict[int, dict[str, Any]] = {}
    for r in reports:
        d = by_id.setdefault(r.system_id, {})
        if r.attitude_rad is not None:
            d["att"] = r
        else:
            d["pos"] = r
    updates: list[StateUpdate] = []
    for sysid, d in by_id.items():
        att: Report | None = d.get("att")
        pos: Report | None = d.get("pos")
        t_pos: float | None = None
        if pos is not None:
            t_pos = pos.t_meas_s
            if t_pos is None:
                t_pos = att.t_meas_s if att is not None else t_receive_s
        updates.append(
            StateUpdate(
                sysid,
                t_pos,
                None if pos is None else pos.position_m,
                None if pos is None else pos.velocity_mps,
                None if att is None else att.t_meas_s,
                None if att is None else att.attitude_rad,
                None if pos is None else pos.icao,
            )
        )
    return updates
