"""The codec's geodesy and field conversions as compiled passes (one broadcast instant).

Where it sits: :func:`atm_dnf.surveillance.codec.ned_to_geodetic` (the encoder's
inverse geodesy), :meth:`atm_dnf.surveillance.codec.Broadcaster.encode` (the
quantised fields) and :func:`atm_dnf.surveillance.codec.position_fields` (the
decoder's fields and geodesy) run these loops over the M transmitters of one
broadcast instant instead of some fifty numpy calls on (M,) arrays.

Same bits as the numpy code they replace: every pass does, element by element,
the same IEEE operations in the same order as the numpy expression it stands for
(``np.radians`` and ``np.degrees`` are a multiplication by ``pi / 180`` and
``180 / pi``; ``np.sin``, ``np.cos``, ``np.sqrt`` and ``np.hypot`` give the bits
of ``math``'s). Three operations stay in numpy between two passes, because numpy
computes them differently from a scalar loop on this kind of machine: the matrix
product of the frame rotation (BLAS), ``w ** 3`` (numpy's SIMD ``power``) and
``np.arctan2`` (SIMD). The tests compare every pass with the numpy reference to
a stated tolerance (bit for bit where the platform's libm agrees, as here).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from atm_dnf.geodesy import WGS84_A_M, WGS84_E2
from atm_dnf.state import BoolArray, FloatArray

DEG_PER_RAD = 180.0 / math.pi  # np.degrees' factor
RAD_PER_DEG = math.pi / 180.0  # np.radians' factor
DEGE7_PER_DEG = 1e7
MM_PER_M = 1000.0
CMPS_PER_MPS = 100.0
CDEG_PER_TURN = 36000.0
LAT_LO, LAT_HI = -900_000_000.0, 900_000_000.0
LON_LO, LON_HI = -1_800_000_000.0, 1_800_000_000.0
I32_LO, I32_HI = -2147483648.0, 2147483647.0
U16_LO, U16_HI = 0.0, 65535.0
I16_LO, I16_HI = -32768.0, 32767.0


# --- encoder: inverse geodesy (fixed-point steps of codec.ned_to_geodetic) ----------------


@njit(cache=True)
def inverse_start(
    ned: FloatArray,
    lat0_deg: float,
    lon0_deg: float,
    lat_deg: FloatArray,
    lon_deg: FloatArray,
    res: FloatArray,
    w: FloatArray,
    n_cos: FloatArray,
) -> None:
    """The inverse's start at the frame origin, shape (M,) each.

    Sets ``lat, lon`` to the origin's [deg], ``res`` (M, 2) to the north and east of
    ``ned`` (M, 3) [m], ``w = sqrt(1 - e2 sin^2(lat))`` and ``n_cos = a / w * cos(lat)``
    [m / rad].
    """
    for i in range(lat_deg.shape[0]):
        lat_deg[i], lon_deg[i] = lat0_deg, lon0_deg
        res[i, 0], res[i, 1] = ned[i, 0], ned[i, 1]
        lat_r = lat0_deg * RAD_PER_DEG
        s = math.sin(lat_r)
        w[i] = math.sqrt(1.0 - WGS84_E2 * s * s)
        n_cos[i] = WGS84_A_M / w[i] * math.cos(lat_r)


@njit(cache=True)
def inverse_step(
    res: FloatArray,
    w_cubed: FloatArray,
    n_cos: FloatArray,
    origin: FloatArray,
    lat_deg: FloatArray,
    lon_deg: FloatArray,
    w: FloatArray,
    offset_out: FloatArray,
) -> None:
    """One fixed-point step of the inverse map and the forward map at its result.

    Parameters
    ----------
    res : ndarray, shape (M, 2)
        North and east residual of the previous step [m].
    w_cubed : ndarray, shape (M,)
        ``w ** 3`` of the previous step (numpy's power).
    n_cos : ndarray, shape (M,)
        Previous ``a / w * cos(lat)`` [m / rad]; set to the new one.
    origin : ndarray, shape (3,)
        ECEF origin of the frame [m].
    lat_deg, lon_deg : ndarray, shape (M,)
        Updated in place by the step [deg].
    w : ndarray, shape (M,)
        Set to ``sqrt(1 - e2 sin^2(lat))`` at the new latitudes.
    offset_out : ndarray, shape (M, 3)
        Set to the ECEF point at zero height minus the origin [m] (the caller
        rotates it into the frame).
    """
    for i in range(lat_deg.shape[0]):
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / w_cubed[i]
        lat_deg[i] = lat_deg[i] + res[i, 0] / meridian * DEG_PER_RAD
        lon_deg[i] = lon_deg[i] + res[i, 1] / n_cos[i] * DEG_PER_RAD
        lat_r, lon_r = lat_deg[i] * RAD_PER_DEG, lon_deg[i] * RAD_PER_DEG
        s, c = math.sin(lat_r), math.cos(lat_r)
        w[i] = math.sqrt(1.0 - WGS84_E2 * s * s)
        n = WGS84_A_M / w[i]
        n_cos[i] = n * c
        offset_out[i, 0] = n_cos[i] * math.cos(lon_r) - origin[0]
        offset_out[i, 1] = n_cos[i] * math.sin(lon_r) - origin[1]
        offset_out[i, 2] = n * (1.0 - WGS84_E2) * s - origin[2]


@njit(cache=True)
def inverse_next(
    ned: FloatArray,
    mapped: FloatArray,
    tol: float,
    res: FloatArray,
    w_cubed: FloatArray,
    n_cos: FloatArray,
    origin: FloatArray,
    lat_deg: FloatArray,
    lon_deg: FloatArray,
    w: FloatArray,
    offset_out: FloatArray,
) -> bool:
    """:func:`inverse_residual` of the previous step, then, unless it has converged (True),
    :func:`inverse_step` (the arguments of the two)."""
    if inverse_residual(ned, mapped, res, tol):
        return True
    inverse_step(res, w_cubed, n_cos, origin, lat_deg, lon_deg, w, offset_out)
    return False


@njit(cache=True)
def inverse_residual(ned: FloatArray, mapped: FloatArray, res_out: FloatArray, tol: float) -> bool:
    """North/east residual ``ned - mapped`` into ``res_out`` (M, 2); True if all below ``tol``."""
    done = True
    for i in range(ned.shape[0]):
        for c in range(2):
            r = ned[i, c] - mapped[i, c]
            res_out[i, c] = r
            if not abs(r) < tol:
                done = False
    return done


# --- encoder: quantised fields (fields._saturate and friends) ------------------------------


@njit(cache=True)
def _quantise(scaled: float, lo: float, hi: float) -> tuple[int, bool]:
    """``fields._saturate`` of one value: rounded to even, clipped; NaN/inf saturate."""
    finite = math.isfinite(scaled)
    rounded = np.rint(scaled) if finite else lo
    saturated = (not finite) or rounded < lo or rounded > hi
    clipped = lo if rounded < lo else hi if rounded > hi else rounded
    return int(clipped), saturated


@njit(cache=True)
def _cdeg(azimuth: float) -> int:
    """``fields.azimuth_to_cdeg`` of one azimuth [rad]."""
    az = azimuth if math.isfinite(azimuth) else 0.0
    cdeg = np.rint(az * DEG_PER_RAD * 100.0)
    return int(cdeg % CDEG_PER_TURN)


@njit(cache=True)
def _position_fields_out(
    lat_deg: FloatArray, lon_deg: FloatArray, alt_m: FloatArray, i: int, out: np.ndarray
) -> bool:
    """lat, lon [degE7] and altitude [mm] of row ``i`` into ``out[i, 0:3]``; saturated?"""
    q, s0 = _quantise(lat_deg[i] * DEGE7_PER_DEG, LAT_LO, LAT_HI)
    out[i, 0] = q
    lon = lon_deg[i]  # inf and NaN saturate as NaN does (without the remainder's warning)
    wrapped = (lon + 180.0) % 360.0 - 180.0 if math.isfinite(lon) else lon
    q, s1 = _quantise(wrapped * DEGE7_PER_DEG, LON_LO, LON_HI)
    out[i, 1] = q
    q, s2 = _quantise(alt_m[i] * MM_PER_M, I32_LO, I32_HI)
    out[i, 2] = q
    return s0 or s1 or s2


@njit(cache=True)
def adsb_fields(
    lat_deg: FloatArray,
    lon_deg: FloatArray,
    alt_m: FloatArray,
    velocity_mps: FloatArray,
    ground_speed_mps: FloatArray,
    course_rad: FloatArray,
    out: np.ndarray,
    saturated: BoolArray,
) -> None:
    """ADSB_VEHICLE's quantised fields of M transmitters.

    Parameters
    ----------
    lat_deg, lon_deg, alt_m : ndarray, shape (M,)
        Geodetic position [deg, deg, m].
    velocity_mps : ndarray, shape (M, 3)
        NED velocity [m/s].
    ground_speed_mps, course_rad : ndarray, shape (M,)
        ``hypot(vn, ve)`` [m/s] and the course sent as heading [rad].
    out : ndarray of int64, shape (M, 6)
        Set to: lat, lon [degE7], altitude [mm], heading [cdeg], hor_velocity,
        ver_velocity (positive up) [cm/s].
    saturated : ndarray of bool, shape (M,)
        Set to: some field of the row hit its range.
    """
    for i in range(lat_deg.shape[0]):
        sat = _position_fields_out(lat_deg, lon_deg, alt_m, i, out)
        out[i, 3] = _cdeg(course_rad[i])
        q, s3 = _quantise(ground_speed_mps[i] * CMPS_PER_MPS, U16_LO, U16_HI)
        out[i, 4] = q
        q, s4 = _quantise(-velocity_mps[i, 2] * CMPS_PER_MPS, I16_LO, I16_HI)
        out[i, 5] = q
        saturated[i] = sat or s3 or s4


@njit(cache=True)
def gpi_fields(
    lat_deg: FloatArray,
    lon_deg: FloatArray,
    alt_m: FloatArray,
    position_m: FloatArray,
    velocity_mps: FloatArray,
    azimuth_rad: FloatArray,
    out: np.ndarray,
    saturated: BoolArray,
) -> None:
    """GLOBAL_POSITION_INT's quantised fields of M transmitters.

    Parameters
    ----------
    lat_deg, lon_deg, alt_m : ndarray, shape (M,)
        Geodetic position [deg, deg, m].
    position_m, velocity_mps : ndarray, shape (M, 3)
        NED position [m] (its down gives relative_alt) and velocity [m/s].
    azimuth_rad : ndarray, shape (M,)
        Heading sent [rad].
    out : ndarray of int64, shape (M, 8)
        Set to: lat, lon [degE7], alt [mm], relative_alt [mm], vx, vy, vz [cm/s],
        hdg [cdeg].
    saturated : ndarray of bool, shape (M,)
        Set to: some field of the row hit its range.
    """
    for i in range(lat_deg.shape[0]):
        sat = _position_fields_out(lat_deg, lon_deg, alt_m, i, out)
        q, s3 = _quantise(-position_m[i, 2] * MM_PER_M, I32_LO, I32_HI)
        out[i, 3] = q
        for c in range(3):
            q, s = _quantise(velocity_mps[i, c] * CMPS_PER_MPS, I16_LO, I16_HI)
            out[i, 4 + c] = q
            sat = sat or s
        out[i, 7] = _cdeg(azimuth_rad[i])
        saturated[i] = sat or s3


@njit(cache=True)
def ground_speed(velocity_mps: FloatArray, out: FloatArray) -> None:
    """``np.hypot(v[:, 0], v[:, 1])`` [m/s] into ``out`` (M,)."""
    for i in range(velocity_mps.shape[0]):
        out[i] = math.hypot(velocity_mps[i, 0], velocity_mps[i, 1])


# --- decoder: position_fields ---------------------------------------------------------------


@njit(cache=True)
def _cdeg_to_azimuth(value: float) -> float:
    """``fields.cdeg_to_azimuth`` of one value."""
    rad = value / 100.0 * RAD_PER_DEG
    wrapped = (rad + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if wrapped == -math.pi else wrapped


@njit(cache=True)
def decoded_fields(
    lat_e7: np.ndarray,
    lon_e7: np.ndarray,
    alt_mm: np.ndarray,
    origin: FloatArray,
    h0_m: float,
    offset_out: FloatArray,
    down_out: FloatArray,
) -> None:
    """The decoder's geodesy up to the rotation: ``geodetic_to_ecef`` at zero height.

    Parameters
    ----------
    lat_e7, lon_e7, alt_mm : ndarray of int64, shape (M,)
        Decoded lat, lon [degE7] and altitude [mm].
    origin : ndarray, shape (3,)
        ECEF origin of the frame [m].
    h0_m : float
        Altitude of z = 0 [m].
    offset_out : ndarray, shape (M, 3)
        Set to: ECEF of (lat, lon, 0) minus the origin [m].
    down_out : ndarray, shape (M,)
        Set to: ``-(h - h0)`` [m].
    """
    for i in range(lat_e7.shape[0]):
        lat = lat_e7[i] / DEGE7_PER_DEG * RAD_PER_DEG
        lon = lon_e7[i] / DEGE7_PER_DEG * RAD_PER_DEG
        sl, cl = math.sin(lat), math.cos(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        offset_out[i, 0] = (n + 0.0) * cl * math.cos(lon) - origin[0]
        offset_out[i, 1] = (n + 0.0) * cl * math.sin(lon) - origin[1]
        offset_out[i, 2] = (n * (1.0 - WGS84_E2) + 0.0) * sl - origin[2]
        down_out[i] = -(alt_mm[i] / MM_PER_M - h0_m)


@njit(cache=True)
def adsb_velocity(
    heading_cdeg: np.ndarray,
    hor_cmps: np.ndarray,
    ver_cmps: np.ndarray,
    flags: np.ndarray,
    heading_ok: BoolArray,
    need_velocity: int,
    vertical_valid: int,
    out: FloatArray,
) -> None:
    """NED velocity [m/s] of ADSB_VEHICLE rows into ``out`` (A, 3) (``position_fields``).

    Horizontal speed only if both velocity flags ``need_velocity`` are set; the course
    only where ``heading_ok``; vertical speed (positive up on the wire) only with
    ``vertical_valid``.
    """
    for i in range(heading_cdeg.shape[0]):
        f = flags[i]
        speed = hor_cmps[i] / CMPS_PER_MPS if (f & need_velocity) == need_velocity else 0.0
        course = _cdeg_to_azimuth(float(heading_cdeg[i]) if heading_ok[i] else 0.0)
        out[i, 0] = speed * math.cos(course)
        out[i, 1] = speed * math.sin(course)
        out[i, 2] = -(ver_cmps[i] / CMPS_PER_MPS) if (f & vertical_valid) != 0 else 0.0


# --- decoder: a whole fleet broadcast instant (fleet_broadcast.unpack_fleet) ---------------


@njit(cache=True)
def _offset_row(
    lat_e7: int,
    lon_e7: int,
    alt_mm: int,
    origin: FloatArray,
    h0_m: float,
    i: int,
    offset_out: FloatArray,
    down_out: FloatArray,
) -> None:
    """Row ``i`` of :func:`decoded_fields`."""
    lat = lat_e7 / DEGE7_PER_DEG * RAD_PER_DEG
    lon = lon_e7 / DEGE7_PER_DEG * RAD_PER_DEG
    sl, cl = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
    offset_out[i, 0] = (n + 0.0) * cl * math.cos(lon) - origin[0]
    offset_out[i, 1] = (n + 0.0) * cl * math.sin(lon) - origin[1]
    offset_out[i, 2] = (n * (1.0 - WGS84_E2) + 0.0) * sl - origin[2]
    down_out[i] = -(alt_mm / MM_PER_M - h0_m)


@njit(cache=True)
def _attitude_rows(
    att: np.ndarray, max_abs_rad: float, angles_out: FloatArray, t_out: FloatArray
) -> bool:
    """Angles (M, 3) [rad] and times (M,) [s] of ATTITUDE payloads; False if an angle is
    not finite or beyond ``max_abs_rad``."""
    for i in range(att.shape[0]):
        row = att[i]
        angles_out[i, 0] = row["roll"]
        angles_out[i, 1] = row["pitch"]
        angles_out[i, 2] = row["yaw"]
        for c in range(3):
            a = angles_out[i, c]
            if not (math.isfinite(a) and abs(a) <= max_abs_rad):
                return False
        t_out[i] = np.int64(row["time_boot_ms"]) / 1000.0
    return True


@njit(cache=True)
def _dege7_valid(lat_e7: int, lon_e7: int) -> bool:
    return abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000


@njit(cache=True)
def fleet_adsb(
    att: np.ndarray,
    pos: np.ndarray,
    origin: FloatArray,
    h0_m: float,
    max_abs_rad: float,
    need_position: int,
    heading_valid: int,
    need_velocity: int,
    vertical_valid: int,
    angles_out: FloatArray,
    t_out: FloatArray,
    offset_out: FloatArray,
    down_out: FloatArray,
    velocity_out: FloatArray,
    icao_out: np.ndarray,
) -> bool:
    """A plain broadcast instant of M (ATTITUDE, ADSB_VEHICLE) pairs in SI units.

    What ``fleet_broadcast.interpret_fleet`` makes of them (through
    ``codec.position_fields``), up to the frame rotation: False where that gives None
    (an angle beyond ``max_abs_rad`` or not finite, position flags missing, an
    impossible heading or lat/lon).

    Parameters
    ----------
    att, pos : structured ndarray, shape (M,)
        ATTITUDE and ADSB_VEHICLE payloads (``PacketArrays.unpack``).
    origin, h0_m : ndarray (3,), float
        ECEF origin [m] and altitude of z = 0 [m] of the frame.
    max_abs_rad : float
        Largest plausible |angle| [rad].
    need_position, heading_valid, need_velocity, vertical_valid : int
        ADSB flag masks (codec's ``_NEED_POSITION``, ``ADSB_FLAGS_VALID_HEADING``,
        ``_NEED_VELOCITY``, ``ADSB_FLAGS_VERTICAL_VELOCITY_VALID``).
    angles_out : ndarray, shape (M, 3)
        Set to: roll, pitch, yaw [rad].
    t_out : ndarray, shape (M,)
        Set to: ATTITUDE time [s] (also the position's).
    offset_out, down_out : ndarray, shapes (M, 3), (M,)
        Set to: ECEF offset from the origin [m] and down [m] (:func:`decoded_fields`).
    velocity_out : ndarray, shape (M, 3)
        Set to: NED velocity [m/s] (:func:`adsb_velocity`).
    icao_out : ndarray of int64, shape (M,)
        Set to: ICAO addresses.
    """
    if not _attitude_rows(att, max_abs_rad, angles_out, t_out):
        return False
    for i in range(pos.shape[0]):
        row = pos[i]
        f = np.int64(row["flags"])
        heading = np.int64(row["heading"])
        lat, lon = int(row["lat"]), int(row["lon"])
        ok_type = (f & need_position) == need_position and (
            (f & heading_valid) == 0 or 0 <= heading < 36000
        )
        if not (ok_type and _dege7_valid(lat, lon)):
            return False
        _offset_row(lat, lon, int(row["altitude"]), origin, h0_m, i, offset_out, down_out)
        hor = np.int64(row["hor_velocity"])
        speed = hor / CMPS_PER_MPS if (f & need_velocity) == need_velocity else 0.0
        course = _cdeg_to_azimuth(float(heading))
        velocity_out[i, 0] = speed * math.cos(course)
        velocity_out[i, 1] = speed * math.sin(course)
        ver = np.int64(row["ver_velocity"])
        velocity_out[i, 2] = -(ver / CMPS_PER_MPS) if (f & vertical_valid) != 0 else 0.0
        icao_out[i] = np.int64(row["ICAO_address"])
    return True


@njit(cache=True)
def fleet_gpi(
    att: np.ndarray,
    pos: np.ndarray,
    origin: FloatArray,
    h0_m: float,
    max_abs_rad: float,
    angles_out: FloatArray,
    t_out: FloatArray,
    offset_out: FloatArray,
    down_out: FloatArray,
    velocity_out: FloatArray,
    t_position_out: FloatArray,
) -> bool:
    """:func:`fleet_adsb` for (ATTITUDE, GLOBAL_POSITION_INT) pairs; ``t_position_out``
    (M,) is set to the position messages' own times [s]; False also for an impossible
    ``hdg`` (neither 65535 nor 0..35999)."""
    if not _attitude_rows(att, max_abs_rad, angles_out, t_out):
        return False
    for i in range(pos.shape[0]):
        row = pos[i]
        hdg = np.int64(row["hdg"])
        lat, lon = int(row["lat"]), int(row["lon"])
        if not ((hdg == 65535 or 0 <= hdg < 36000) and _dege7_valid(lat, lon)):
            return False
        _offset_row(lat, lon, int(row["alt"]), origin, h0_m, i, offset_out, down_out)
        velocity_out[i, 0] = np.int64(row["vx"]) / CMPS_PER_MPS
        velocity_out[i, 1] = np.int64(row["vy"]) / CMPS_PER_MPS
        velocity_out[i, 2] = np.int64(row["vz"]) / CMPS_PER_MPS
        t_position_out[i] = np.int64(row["time_boot_ms"]) / 1000.0
    return True
