"""The per-step work of a JSBSim fleet in compiled calls: the read-back and the target clip.

Where it sits: at the end of every step :class:`~atm_dnf.dynamics.jsbsim_model.JSBSimModel`
calls the cached property getters of every aircraft (its
:class:`~atm_dnf.dynamics.jsbsim_fdm.FdmSample` fields, in their order, then the
autopilot backend's read-back flags) as one flat list into an (N, K) array.
:func:`fleet_readback` turns that array into the FleetState table and finds the first
aircraft that may have failed, in one call instead of a Python loop per aircraft. A
flagged aircraft is then checked again by the exact slow path
(:func:`~atm_dnf.dynamics.jsbsim_failures.check_samples`), which names the failure.

The arithmetic is that of :meth:`atm_dnf.geodesy.FastLocalFrame.geodetic_to_ned`,
:func:`autopilot.pid.wrap_pi` and :func:`atm_dnf.units.ft_to_m`, operation for
operation, so the table equals theirs bit for bit (tested).

Adding a property to the read-back (e.g. more body rates): add the field to
:class:`~atm_dnf.dynamics.jsbsim_fdm.FdmSample` and its property to
``SAMPLE_PROPERTIES``; it is then read, tested for NaN and infinity here, and
reachable by name (:func:`readback_columns` locates every column by field name).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from atm_dnf.dynamics.jsbsim_fdm import FdmSample
from atm_dnf.geodesy import WGS84_A_M, WGS84_E2, FastLocalFrame
from atm_dnf.state import BoolArray, FloatArray
from atm_dnf.units import ft_to_m

#: FdmSample fields the kernel uses, in the order of :func:`readback_columns`.
KERNEL_FIELDS = (
    "lat_deg",
    "lon_deg",
    "alt_m",
    "bank_rad",
    "gamma_rad",
    "course_rad",
    "airspeed_fps",
    "agl_ft",
    "alpha_rad",
    "pitch_rad",
)

#: Columns of the table :func:`fleet_readback` writes, shape (N, 7).
TABLE_COLUMNS = ("north_m", "east_m", "down_m", "bank_rad", "gamma_rad", "course_rad", "speed_mps")

IntArray = NDArray[np.int64]

_DEG_TO_RAD = math.pi / 180.0  # math.radians multiplies by this constant
_TWO_PI = 2.0 * math.pi


def readback_columns(flag_column: int) -> IntArray:
    """Column indices of :data:`KERNEL_FIELDS` in a read-back row, then ``flag_column``.

    Parameters
    ----------
    flag_column : int
        Column of the autopilot's non-finite flag (-1: none).

    Returns
    -------
    ndarray of int64, shape (len(KERNEL_FIELDS) + 1,)
    """
    fields = FdmSample._fields
    return np.array([fields.index(f) for f in KERNEL_FIELDS] + [flag_column], dtype=np.int64)


def frame_parameters(frame: FastLocalFrame) -> FloatArray:
    """(r00, r01, r02, r10, r11, r12, ox, oy, oz, h0) of a frame and the metres per foot
    (``ft_to_m(1.0)``, the one factor of :func:`atm_dnf.units.ft_to_m`), shape (11,)."""
    (r00, r01, r02), (r10, r11, r12) = frame._rot
    return np.array(
        [r00, r01, r02, r10, r11, r12, frame._ox, frame._oy, frame._oz, frame._h0, ft_to_m(1.0)]
    )


@njit(cache=True)
def fleet_readback(
    values: FloatArray,
    n_fields: int,
    columns: IntArray,
    limits: FloatArray,
    frame: FloatArray,
    table: FloatArray,
) -> int:
    """Write the FleetState table of a read-back and return the first suspect aircraft.

    Parameters
    ----------
    values : ndarray, shape (N, K)
        Per aircraft: the FdmSample fields (JSBSim's units), then K - ``n_fields``
        autopilot flags.
    n_fields : int
        Number of FdmSample fields (every one is tested for NaN and infinity).
    columns : ndarray of int64, shape (11,)
        :func:`readback_columns`.
    limits : ndarray, shape (N, 6)
        (min AGL [ft], stall alpha [rad], min airspeed [ft/s], max bank, min pitch,
        max pitch [rad]) per aircraft.
    frame : ndarray, shape (11,)
        :func:`frame_parameters`.
    table : ndarray, shape (N, 7)
        Output, :data:`TABLE_COLUMNS`: NED position [m], (bank, flight path, course
        wrapped to (-pi, pi]) [rad], true airspeed [m/s].

    Returns
    -------
    int
        Index of the first aircraft with a non-finite value, a broken failure
        threshold or a raised autopilot non-finite flag; -1 if none.
    """
    r00, r01, r02, r10, r11, r12 = frame[0], frame[1], frame[2], frame[3], frame[4], frame[5]
    ox, oy, oz, h0, m_per_ft = frame[6], frame[7], frame[8], frame[9], frame[10]
    c_lat, c_lon, c_alt, c_bank = columns[0], columns[1], columns[2], columns[3]
    c_gamma, c_course, c_speed, c_agl = columns[4], columns[5], columns[6], columns[7]
    c_alpha, c_pitch, c_flag = columns[8], columns[9], columns[10]
    suspect = -1
    for i in range(values.shape[0]):
        lat = values[i, c_lat] * _DEG_TO_RAD
        lon = values[i, c_lon] * _DEG_TO_RAD
        sl, cl = math.sin(lat), math.cos(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        dx = n * cl * math.cos(lon) - ox
        dy = n * cl * math.sin(lon) - oy
        dz = n * (1.0 - WGS84_E2) * sl - oz
        table[i, 0] = r00 * dx + r01 * dy + r02 * dz
        table[i, 1] = r10 * dx + r11 * dy + r12 * dz
        table[i, 2] = h0 - values[i, c_alt]
        table[i, 3] = values[i, c_bank]
        table[i, 4] = values[i, c_gamma]
        a = np.fmod(values[i, c_course] + math.pi, _TWO_PI)  # exact, as math.fmod
        if a <= 0.0:
            a += _TWO_PI
        table[i, 5] = a - math.pi
        table[i, 6] = values[i, c_speed] * m_per_ft  # ft_to_m
        if suspect >= 0:
            continue
        finite = True
        for k in range(n_fields):
            if not math.isfinite(values[i, k]):
                finite = False
        pitch = values[i, c_pitch]
        if (
            not finite
            or (c_flag >= 0 and values[i, c_flag] != 0.0)
            or values[i, c_agl] < limits[i, 0]
            or values[i, c_alpha] > limits[i, 1]
            or values[i, c_speed] < limits[i, 2]
            or abs(values[i, c_bank]) > limits[i, 3]
            or not limits[i, 4] <= pitch <= limits[i, 5]
        ):
            suspect = i
    return suspect


@njit(cache=True)
def clip_targets(
    u_mps: FloatArray,
    omega_radps: FloatArray,
    low: FloatArray,
    high: FloatArray,
    flown: FloatArray,
    saturated: BoolArray,
) -> None:
    """The held command as flown: (speed, flight-path rate, course rate) clipped to bounds.

    Parameters
    ----------
    u_mps : ndarray, shape (N,)
        Commanded speeds [m/s].
    omega_radps : ndarray, shape (N, 3)
        Commanded (bank, elevation, azimuth) rates [rad/s]; the bank rate is not flown.
    low, high : ndarray, shape (N, 3)
        Bounds of (speed, flight-path rate, course rate).
    flown : ndarray, shape (N, 3)
        Output: ``min(max(target, low), high)`` (NaN passes through, as numpy's).
    saturated : ndarray of bool, shape (N,)
        Output: a bound changed the row.
    """
    for i in range(u_mps.shape[0]):
        changed = False
        for c in range(3):
            x = u_mps[i] if c == 0 else omega_radps[i, c]
            y = x
            if not y >= low[i, c]:  # np.maximum: NaN stays NaN
                y = low[i, c] if not np.isnan(y) else y
            if not y <= high[i, c]:
                y = high[i, c] if not np.isnan(y) else y
            flown[i, c] = y
            changed |= y != x
        saturated[i] = changed


#: FdmSample fields :func:`fleet_airframes` reads, in the order of its ``columns``.
AIRFRAME_FIELDS = (
    "lat_deg",
    "lon_deg",
    "alt_m",
    "airspeed_fps",
    "gamma_rad",
    "course_rad",
    "bank_rad",
    "pitch_rad",
    "p_radps",
    "q_radps",
    "r_radps",
    "alpha_rad",
    "beta_rad",
)


def airframe_columns() -> IntArray:
    """Column indices of :data:`AIRFRAME_FIELDS` in a read-back row, shape (13,)."""
    fields = FdmSample._fields
    return np.array([fields.index(f) for f in AIRFRAME_FIELDS], dtype=np.int64)


@njit(cache=True)
def fleet_airframes(
    values: FloatArray, columns: IntArray, frame: FloatArray, airframes: FloatArray
) -> None:
    """Every aircraft's :class:`autopilot.AirframeState` fields from a read-back.

    The arithmetic of :func:`~atm_dnf.dynamics.jsbsim_backends.airframe_of` (and of
    :func:`fleet_readback`), operation for operation: equal bit for bit (tested).

    Parameters
    ----------
    values : ndarray, shape (N, K)
        Per aircraft: the FdmSample fields (JSBSim's units), then any flags.
    columns : ndarray of int64, shape (13,)
        :func:`airframe_columns`.
    frame : ndarray, shape (11,)
        :func:`frame_parameters`.
    airframes : ndarray, shape (N, 13)
        Output: north, east, down [m], true airspeed [m/s], flight path, course
        wrapped to (-pi, pi], bank, pitch [rad], p, q, r [rad/s], alpha, beta [rad].
    """
    r00, r01, r02, r10, r11, r12 = frame[0], frame[1], frame[2], frame[3], frame[4], frame[5]
    ox, oy, oz, h0, m_per_ft = frame[6], frame[7], frame[8], frame[9], frame[10]
    for i in range(values.shape[0]):
        row = values[i]
        lat = row[columns[0]] * _DEG_TO_RAD
        lon = row[columns[1]] * _DEG_TO_RAD
        sl, cl = math.sin(lat), math.cos(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        dx = n * cl * math.cos(lon) - ox
        dy = n * cl * math.sin(lon) - oy
        dz = n * (1.0 - WGS84_E2) * sl - oz
        out = airframes[i]
        out[0] = r00 * dx + r01 * dy + r02 * dz
        out[1] = r10 * dx + r11 * dy + r12 * dz
        out[2] = h0 - row[columns[2]]
        out[3] = row[columns[3]] * m_per_ft  # ft_to_m
        out[4] = row[columns[4]]
        a = np.fmod(row[columns[5]] + math.pi, _TWO_PI)  # exact, as math.fmod
        if a <= 0.0:
            a += _TWO_PI
        out[5] = a - math.pi
        for k in range(6, 13):
            out[k] = row[columns[k]]
