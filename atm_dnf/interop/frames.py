"""True headings at an aircraft's position and azimuths in the scenario's NED frame.

A scenario's azimuth is measured from the north of its origin's tangent plane
(``atm_dnf.geodesy.LocalFrame``); BlueSky's heading is the true heading at the
aircraft's own position. The two differ by the meridian convergence, about
``delta_lon * sin(lat)``: 0.6 deg for an aircraft 60 km east of an origin at
47 N, six times the 0.1 deg the export promises. The conversion is exact for
the frame's map (north and east of the ellipsoid point, projected along the
origin's down axis onto its tangent plane): a horizontal direction at the
aircraft is the tangent vector of the ellipsoid whose projection onto the
plane has that azimuth.
"""

from __future__ import annotations

import math

import numpy as np

from atm_dnf.geodesy import FloatArray, LocalFrame


def ned_rotation(lat_deg: float, lon_deg: float) -> FloatArray:
    """ECEF -> local NED rotation at ``(lat_deg, lon_deg)``, shape (3, 3), rows N, E, D."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])


def true_heading_deg(
    frame: LocalFrame, lat_deg: float, lon_deg: float, azimuth_rad: float
) -> float:
    """True heading [deg, 0-360) at a point of a direction of the frame's ``azimuth_rad``."""
    plane = ned_rotation(frame.lat0_deg, frame.lon0_deg)
    local = ned_rotation(lat_deg, lon_deg)
    u = plane[:2].T @ np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])
    down0, up = plane[2], -local[2]
    v = u - (u @ up) / (down0 @ up) * down0  # tangent at the point, same projection
    return math.degrees(math.atan2(float(local[1] @ v), float(local[0] @ v))) % 360.0


def azimuth_rad(frame: LocalFrame, lat_deg: float, lon_deg: float, heading_deg: float) -> float:
    """The frame's azimuth [rad, (-pi, pi]] of true heading ``heading_deg`` at a point."""
    plane = ned_rotation(frame.lat0_deg, frame.lon0_deg)
    local = ned_rotation(lat_deg, lon_deg)
    h = math.radians(heading_deg)
    v = local[:2].T @ np.array([math.cos(h), math.sin(h)])
    return math.atan2(float(plane[1] @ v), float(plane[0] @ v))
