"""The fleet's broadcast payloads filled in one compiled pass per message type.

Where it sits: :meth:`atm_dnf.surveillance.codec.Broadcaster.encode` fills the
structured payload arrays of :class:`~atm_dnf.surveillance.packet_arrays.PacketArrays`
(pymavlink's payload layout) with these loops instead of one numpy assignment and
range check per field; :meth:`~atm_dnf.surveillance.packet_arrays.PacketArrays.frame`
then frames them. The values are those :meth:`PacketArrays.payloads` stores (a
float64 assigned to a float32 field rounds to nearest, as numpy's cast and
``struct.pack`` do), so the packets are the same bytes (tested against pymavlink's
``pack``).

The integer fields come quantised and clipped to their types' ranges
(:mod:`~atm_dnf.surveillance.geodesy_kernel`), so only the float32 fields can hold a
value ``struct.pack`` refuses (beyond float32, and NaN or inf, which go to pymavlink
as before): the fills return False then, and the caller packs every packet with
pymavlink.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from atm_dnf.state import FloatArray

FLOAT32_MAX = float(np.finfo(np.float32).max)


@njit(cache=True)
def _fits_float32(x: float) -> bool:
    return abs(x) <= FLOAT32_MAX  # False for NaN


@njit(cache=True)
def fill_attitude(
    rec: np.ndarray, time_boot_ms: int, attitude_rad: FloatArray, rates_radps: FloatArray
) -> bool:
    """ATTITUDE payloads of M transmitters; False (``rec`` partly filled) if a float
    field would not pack.

    Parameters
    ----------
    rec : structured ndarray, shape (M,)
        ATTITUDE payloads (``PacketArrays(MAVLink_attitude_message).dtype``); set.
    time_boot_ms : int
        Measurement time [ms] of every row.
    attitude_rad : ndarray, shape (M, 3)
        roll, pitch, yaw [rad].
    rates_radps : ndarray, shape (M, 3)
        rollspeed, pitchspeed, yawspeed [rad/s].
    """
    for i in range(rec.shape[0]):
        for c in range(3):
            if not (_fits_float32(attitude_rad[i, c]) and _fits_float32(rates_radps[i, c])):
                return False
        row = rec[i]
        row["time_boot_ms"] = time_boot_ms
        row["roll"] = attitude_rad[i, 0]
        row["pitch"] = attitude_rad[i, 1]
        row["yaw"] = attitude_rad[i, 2]
        row["rollspeed"] = rates_radps[i, 0]
        row["pitchspeed"] = rates_radps[i, 1]
        row["yawspeed"] = rates_radps[i, 2]
    return True


@njit(cache=True)
def fill_adsb(rec: np.ndarray, fields: np.ndarray) -> None:
    """The varying fields of M ADSB_VEHICLE payloads (the rest is the caller's template).

    Parameters
    ----------
    rec : structured ndarray, shape (M,)
        ADSB_VEHICLE payloads; lat, lon, altitude, heading, hor_velocity and
        ver_velocity set.
    fields : ndarray of int64, shape (M, 6)
        Those fields in that order (``geodesy_kernel.adsb_fields``).
    """
    for i in range(rec.shape[0]):
        row = rec[i]
        row["lat"] = fields[i, 0]
        row["lon"] = fields[i, 1]
        row["altitude"] = fields[i, 2]
        row["heading"] = fields[i, 3]
        row["hor_velocity"] = fields[i, 4]
        row["ver_velocity"] = fields[i, 5]


@njit(cache=True)
def fill_gpi(rec: np.ndarray, time_boot_ms: int, fields: np.ndarray) -> None:
    """Every field of M GLOBAL_POSITION_INT payloads.

    Parameters
    ----------
    rec : structured ndarray, shape (M,)
        GLOBAL_POSITION_INT payloads; set.
    time_boot_ms : int
        Measurement time [ms] of every row.
    fields : ndarray of int64, shape (M, 8)
        lat, lon, alt, relative_alt, vx, vy, vz, hdg (``geodesy_kernel.gpi_fields``).
    """
    for i in range(rec.shape[0]):
        row = rec[i]
        row["time_boot_ms"] = time_boot_ms
        row["lat"] = fields[i, 0]
        row["lon"] = fields[i, 1]
        row["alt"] = fields[i, 2]
        row["relative_alt"] = fields[i, 3]
        row["vx"] = fields[i, 4]
        row["vy"] = fields[i, 5]
        row["vz"] = fields[i, 6]
        row["hdg"] = fields[i, 7]
