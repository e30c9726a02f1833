"""The scenario's local NED frame <-> WGS-84 geodetic (the frames at the JSBSim boundary).

The scenario's local frame is NED around the geodetic origin ``(lat0, lon0, h0)``
of ``[world]``. North and east are the exact WGS-84 tangent plane at the
origin (geodetic -> ECEF -> rotate); down is the altitude difference
``z = -(h - h0)``, so that a flight level stays at constant ``z`` (the tangent
plane's own down axis would drop away from the curved earth by ``d^2 / 2R``,
about 200 m at 50 km). The inverse is solved by fixed-point iteration on the
horizontal coordinates and is exact to well below a millimetre.

Everything else in the project is SI and local NED; JSBSim speaks geodetic
degrees (here) and feet and knots (:mod:`atm_dnf.units`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

WGS84_A_M = 6378137.0  # [m] semi-major axis
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike) -> FloatArray:
    """WGS-84 geodetic -> ECEF.

    Parameters
    ----------
    lat_deg, lon_deg : array_like, shape (...)
        Geodetic latitude and longitude [deg].
    h_m : array_like, shape (...)
        Height above the ellipsoid [m].

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF (x, y, z) [m].
    """
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(h_m, dtype=float)
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    x = (n + h) * cl * np.cos(lon)
    y = (n + h) * cl * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sl
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF -> WGS-84 geodetic (Bowring start, three Newton-like refinements).

    Parameters
    ----------
    ecef_m : array_like, shape (..., 3)
        ECEF (x, y, z) [m].

    Returns
    -------
    lat_deg, lon_deg, h_m : ndarray, shape (...)
        Geodetic latitude, longitude [deg] and ellipsoidal height [m]; exact to
        well below 1e-9 m for heights between -10 km and 1000 km.
    """
    p_ecef = np.asarray(ecef_m, dtype=float)
    x, y, z = p_ecef[..., 0], p_ecef[..., 1], p_ecef[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - WGS84_E2))
    h = np.zeros_like(p)
    for _ in range(5):
        sl = np.sin(lat)
        n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sl * sl)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1.0 - WGS84_E2 * n / (n + h)))
    return np.degrees(lat), np.degrees(lon), h


@dataclass(frozen=True)
class LocalFrame:
    """The scenario's local NED frame around a geodetic origin.

    Parameters
    ----------
    lat0_deg, lon0_deg : float
        Geodetic latitude and longitude of the origin [deg].
    h0_m : float
        Altitude of ``z = 0`` [m] (JSBSim's sea-level altitude is used as the
        ellipsoidal height: the geoid undulation is a constant offset that
        cancels in ``z = -(h - h0)``).
    """

    lat0_deg: float
    lon0_deg: float
    h0_m: float

    def _rotation(self) -> FloatArray:
        """ECEF -> NED rotation at the origin, shape (3, 3), rows = N, E, D."""
        lat, lon = np.radians(self.lat0_deg), np.radians(self.lon0_deg)
        sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
        return np.array(
            [
                [-sl * co, -sl * so, cl],
                [-so, co, 0.0],
                [-cl * co, -cl * so, -sl],
            ]
        )

    def _origin_ecef(self) -> FloatArray:
        return geodetic_to_ecef(self.lat0_deg, self.lon0_deg, 0.0)

    def geodetic_to_ned(self, lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike) -> FloatArray:
        """Geodetic -> local NED.

        Parameters
        ----------
        lat_deg, lon_deg : array_like, shape (...)
            Geodetic latitude and longitude [deg].
        h_m : array_like, shape (...)
            Altitude [m], same datum as ``h0_m``.

        Returns
        -------
        ndarray, shape (..., 3)
            (north, east, down) [m]: north and east on the exact tangent plane
            of the point projected to the ellipsoid, down ``= -(h - h0)``.
        """
        h = np.asarray(h_m, dtype=float)
        # Horizontal position from the ellipsoid-surface point, so that north and
        # east do not depend on altitude (a climb is purely -z).
        ecef = geodetic_to_ecef(lat_deg, lon_deg, np.zeros_like(h))
        ned = (ecef - self._origin_ecef()) @ self._rotation().T
        ned[..., 2] = -(h - self.h0_m)
        return ned

    def ned_to_geodetic(self, ned_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Local NED -> geodetic, the exact inverse of :meth:`geodetic_to_ned`.

        Parameters
        ----------
        ned_m : array_like, shape (..., 3)
            (north, east, down) [m].

        Returns
        -------
        lat_deg, lon_deg, h_m : ndarray, shape (...)
        """
        ned = np.asarray(ned_m, dtype=float)
        rot = self._rotation()
        origin = self._origin_ecef()
        h = self.h0_m - ned[..., 2]
        # The ellipsoid point whose tangent-plane coordinates are (N, E, d) for some
        # depth d: walk along the plane's down axis until the ellipsoidal height is
        # zero. Moving by dd changes the height by -dd cos(theta), theta the angle
        # between the two normals, so the Newton step uses that cosine.
        down0 = rot[2]
        d = np.zeros(ned.shape[:-1])
        lat = lon = np.zeros(ned.shape[:-1])
        for _ in range(10):
            plane = np.concatenate([ned[..., :2], d[..., None]], axis=-1)
            lat, lon, h_ell = ecef_to_geodetic(origin + plane @ rot)
            la, lo = np.radians(lat), np.radians(lon)
            up = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
            cos_theta = -(up @ down0)
            d = d + h_ell / cos_theta
            if np.all(np.abs(h_ell) < 1e-9):
                break
        return lat, lon, h


class FastLocalFrame:
    """Scalar (pure ``math``) version of :meth:`LocalFrame.geodetic_to_ned` for one point.

    The JSBSim model converts every aircraft at every step; for a handful of
    points, scalar arithmetic is several times cheaper than numpy calls. It
    agrees with :class:`LocalFrame` to rounding (tested).

    Parameters
    ----------
    frame : LocalFrame
    """

    def __init__(self, frame: LocalFrame) -> None:
        self.frame = frame
        rot = frame._rotation()
        self._rot = [[float(v) for v in row] for row in rot[:2]]
        origin = frame._origin_ecef()
        self._ox, self._oy, self._oz = (float(v) for v in origin)
        self._h0 = frame.h0_m

    def geodetic_to_ned(
        self, lat_deg: float, lon_deg: float, h_m: float
    ) -> tuple[float, float, float]:
        """(north, east, down) [m] of one point, as :meth:`LocalFrame.geodetic_to_ned`."""
        lat = math.radians(lat_deg)
        lon = math.radians(lon_deg)
        sl, cl = math.sin(lat), math.cos(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
        dx = n * cl * math.cos(lon) - self._ox
        dy = n * cl * math.sin(lon) - self._oy
        dz = n * (1.0 - WGS84_E2) * sl - self._oz
        r0, r1 = self._rot
        return (
            r0[0] * dx + r0[1] * dy + r0[2] * dz,
            r1[0] * dx + r1[1] * dy + r1[2] * dz,
            self._h0 - h_m,
        )
