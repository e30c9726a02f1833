"""Conversions between SI values and the integer fields of the MAVLink messages.

Where it sits: the codec (:mod:`atm_dnf.surveillance.codec`) turns a sender's
state into field values with these functions and a receiver turns the fields
back. Every conversion is one small vectorised function, tested on its own for
a round trip within half a least significant bit (LSB), its sign convention and
its behaviour at the field limits.

Field limits: a value beyond the range of its integer type *saturates* at the
nearest representable value, and the ``saturated`` mask of the returned
:class:`Quantised` says so (the codec counts it and reports an event). Rounding
is to the nearest integer (ties to even), so inside the range the quantisation
error is at most half an LSB.

Resolutions (half an LSB is the worst-case round-trip error):

=====================  ==========  ==========================================
field                  LSB         half an LSB in SI
=====================  ==========  ==========================================
lat / lon (degE7)      1e-7 deg    5e-8 deg: 0.55 cm north; 0.55 cm * cos(lat) east
altitude (mm)          1 mm        0.5 mm
heading (cdeg)         0.01 deg    8.7e-5 rad
velocity (cm/s)        1 cm/s      0.005 m/s
time_boot_ms (ms)      1 ms        0.5 ms
=====================  ==========  ==========================================

Sign conventions: ADSB_VEHICLE ``ver_velocity`` is positive UP;
GLOBAL_POSITION_INT ``vz`` is positive DOWN (like NED). Heading is the course
over ground, clockwise from north, in ``[0, 36000)`` cdeg.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

INT16_MIN, INT16_MAX = -(2**15), 2**15 - 1
UINT16_MAX = 2**16 - 1
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
UINT32_MOD = 2**32

DEGE7_PER_DEG = 1e7  # [degE7 / deg]
MM_PER_M = 1000.0  # [mm / m]
CMPS_PER_MPS = 100.0  # [(cm/s) / (m/s)]
CDEG_PER_TURN = 36000  # [cdeg] one full turn
MS_PER_S = 1000.0  # [ms / s]


class Quantised(NamedTuple):
    """Integer field values and where the SI value was beyond the field range.

    Attributes
    ----------
    value : ndarray of int64, shape (...)
        Field values, always inside the range of the field type.
    saturated : ndarray of bool, shape (...)
        True where the SI value had to be clipped to the range.
    """

    value: IntArray
    saturated: BoolArray


def _saturate(scaled: FloatArray, lo: Any, hi: Any) -> Quantised:
    """Round ``scaled`` to integers and clip to ``[lo, hi]`` (NaN saturates to ``lo``)."""
    scaled = np.asarray(scaled, dtype=float)
    finite = np.isfinite(scaled)
    rounded = np.rint(np.where(finite, scaled, lo))
    saturated = ~finite | (rounded < lo) | (rounded > hi)
    return Quantised(np.clip(rounded, lo, hi).astype(np.int64), saturated)


def saturate_rows(rows: Sequence[tuple[FloatArray, tuple[int, int]]]) -> list[Quantised]:
    """Several quantisations of (M,) arrays in one set of numpy calls (an encoder's fields).

    Each row is ``(scaled, (lo, hi))``: the field value before rounding (the ``*_scaled``
    functions) and its range (the ``*_RANGE`` constants); the result of each is the
    same as its quantiser's (e.g. ``saturate_rows([(lat_scaled(x), LAT_RANGE)])[0]`` is
    ``lat_to_dege7(x)``), element by element.
    """
    scaled = np.stack([np.asarray(r, dtype=float) for r, _ in rows])
    bounds = np.array([b for _, b in rows], dtype=float)
    q = _saturate(scaled, bounds[:, :1], bounds[:, 1:])
    return [Quantised(q.value[k], q.saturated[k]) for k in range(len(rows))]


LAT_RANGE = (-900_000_000, 900_000_000)  # [degE7] +-90 deg
LON_RANGE = (-1_800_000_000, 1_800_000_000)  # [degE7] +-180 deg
MM_RANGE = (INT32_MIN, INT32_MAX)  # [mm] int32
CMPS_U16_RANGE = (0, UINT16_MAX)  # [cm/s] uint16
CMPS_I16_RANGE = (INT16_MIN, INT16_MAX)  # [cm/s] int16


def lat_scaled(lat_deg: ArrayLike) -> FloatArray:
    """Latitude [deg] in degE7, before rounding."""
    return np.asarray(lat_deg, dtype=float) * DEGE7_PER_DEG


def lon_scaled(lon_deg: ArrayLike) -> FloatArray:
    """Longitude [deg] wrapped to [-180, 180) in degE7, before rounding."""
    lon = np.asarray(lon_deg, dtype=float)
    wrapped: FloatArray = np.mod(lon + 180.0, 360.0) - 180.0
    return wrapped * DEGE7_PER_DEG


def mm_scaled(alt_m: ArrayLike) -> FloatArray:
    """Length [m] in mm, before rounding."""
    return np.asarray(alt_m, dtype=float) * MM_PER_M


def cmps_scaled(speed_mps: ArrayLike) -> FloatArray:
    """Speed or velocity component [m/s] in cm/s, before rounding."""
    return np.asarray(speed_mps, dtype=float) * CMPS_PER_MPS


# --- latitude / longitude: int32 degE7 -------------------------------------------------


def lat_to_dege7(lat_deg: ArrayLike) -> Quantised:
    """Latitude [deg] -> int32 degE7; beyond +-90 deg saturates."""
    return _saturate(lat_scaled(lat_deg), *LAT_RANGE)


def lon_to_dege7(lon_deg: ArrayLike) -> Quantised:
    """Longitude [deg] -> int32 degE7, wrapped to [-180, 180) deg first (never saturates
    for finite input)."""
    return _saturate(lon_scaled(lon_deg), *LON_RANGE)


def dege7_to_deg(value: ArrayLike) -> FloatArray:
    """degE7 field -> degrees (latitude or longitude)."""
    return np.asarray(value, dtype=float) / DEGE7_PER_DEG


def dege7_valid(lat: ArrayLike, lon: ArrayLike) -> BoolArray:
    """Whether decoded lat/lon fields are physically possible (|lat| <= 90, |lon| <= 180 deg)."""
    lat_a = np.abs(np.asarray(lat, dtype=np.int64))
    lon_a = np.abs(np.asarray(lon, dtype=np.int64))
    return (lat_a <= 900_000_000) & (lon_a <= 1_800_000_000)


# --- altitude: int32 mm -----------------------------------------------------------------


def m_to_mm(alt_m: ArrayLike) -> Quantised:
    """Altitude [m] -> int32 mm (saturates beyond +-2147 km)."""
    return _saturate(mm_scaled(alt_m), *MM_RANGE)


def mm_to_m(value: ArrayLike) -> FloatArray:
    """int32 mm field -> metres."""
    return np.asarray(value, dtype=float) / MM_PER_M


# --- heading / course: uint16 cdeg in [0, 36000) ---------------------------------------------


def azimuth_to_cdeg(azimuth_rad: ArrayLike) -> IntArray:
    """Azimuth (clockwise from north) [rad] -> uint16 cdeg in ``[0, 35999]``.

    Angles wrap, so this never saturates for finite input (NaN gives 0).
    """
    az = np.asarray(azimuth_rad, dtype=float)
    cdeg = np.rint(np.degrees(np.where(np.isfinite(az), az, 0.0)) * 100.0)
    return np.mod(cdeg, CDEG_PER_TURN).astype(np.int64)


def cdeg_to_azimuth(value: ArrayLike) -> FloatArray:
    """uint16 cdeg field -> azimuth [rad] wrapped to (-pi, pi]."""
    rad = np.radians(np.asarray(value, dtype=float) / 100.0)
    wrapped = np.mod(rad + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def cdeg_valid(value: ArrayLike) -> BoolArray:
    """Whether a decoded heading field is in ``[0, 35999]``."""
    v = np.asarray(value, dtype=np.int64)
    return (v >= 0) & (v < CDEG_PER_TURN)


# --- speeds: cm/s --------------------------------------------------------------------------


def speed_to_cmps_u16(speed_mps: ArrayLike) -> Quantised:
    """Non-negative speed [m/s] -> uint16 cm/s; above 655.35 m/s (or negative) saturates."""
    return _saturate(cmps_scaled(speed_mps), *CMPS_U16_RANGE)


def velocity_to_cmps_i16(velocity_mps: ArrayLike) -> Quantised:
    """Signed velocity component [m/s] -> int16 cm/s; beyond +-327.67 m/s saturates."""
    return _saturate(cmps_scaled(velocity_mps), *CMPS_I16_RANGE)


def cmps_to_mps(value: ArrayLike) -> FloatArray:
    """cm/s field (uint16 or int16) -> m/s (sign kept)."""
    return np.asarray(value, dtype=float) / CMPS_PER_MPS


def adsb_ver_velocity(v_down_mps: ArrayLike) -> Quantised:
    """NED down velocity [m/s] -> ADSB_VEHICLE ``ver_velocity`` (int16 cm/s, positive UP)."""
    return velocity_to_cmps_i16(-np.asarray(v_down_mps, dtype=float))


def adsb_ver_velocity_to_down(value: ArrayLike) -> FloatArray:
    """ADSB_VEHICLE ``ver_velocity`` (positive UP) -> NED down velocity [m/s]."""
    return -cmps_to_mps(value)


def gpi_vz(v_down_mps: ArrayLike) -> Quantised:
    """NED down velocity [m/s] -> GLOBAL_POSITION_INT ``vz`` (int16 cm/s, positive DOWN)."""
    return velocity_to_cmps_i16(v_down_mps)


def gpi_vz_to_down(value: ArrayLike) -> FloatArray:
    """GLOBAL_POSITION_INT ``vz`` (positive DOWN) -> NED down velocity [m/s]."""
    return cmps_to_mps(value)


# --- time: uint32 ms since the start of the run ------------------------------------------


def s_to_ms_u32(t_s: ArrayLike) -> IntArray:
    """Time since the start of the run [s] -> uint32 ``time_boot_ms`` (wraps after 49.7 d)."""
    ms = np.rint(np.asarray(t_s, dtype=float) * MS_PER_S).astype(np.int64)
    return np.mod(ms, UINT32_MOD)


def s_to_ms_u32_scalar(t_s: float) -> int:
    """:func:`s_to_ms_u32` of one time, in Python arithmetic (the same value: ``round``
    rounds half to even as ``np.rint`` does)."""
    return round(float(t_s) * MS_PER_S) % UINT32_MOD


def ms_to_s(value: ArrayLike) -> FloatArray:
    """``time_boot_ms`` field -> seconds."""
    return np.asarray(value, dtype=float) / MS_PER_S


# --- identity -----------------------------------------------------------------------------

ICAO_BASE = 0xA80000  # 24-bit ICAO addresses of the simulated fleet: base + system id


def icao_address(system_id: int) -> int:
    """The (made-up, 24-bit) ICAO address of the aircraft with MAVLink ``system_id``."""
    if not 0 < system_id < 256:
        raise ValueError(f"system_id: expected 1..255, got {system_id}")
    return ICAO_BASE + system_id


def callsign_field(name: str) -> bytes:
    """An agent name as an ADS-B callsign: at most 8 characters of A-Z, 0-9 and space
    (any other character becomes a space)."""
    cleaned = "".join(c if c.isascii() and c.isalnum() else " " for c in name.upper())
    return cleaned[:8].encode("ascii")
