"""Geodesy at the JSBSim boundary: WGS-84 round trips, a hand-computed point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atm_dnf.geodesy import (
    WGS84_A_M,
    FastLocalFrame,
    LocalFrame,
    ecef_to_geodetic,
    geodetic_to_ecef,
)

ROUND_TRIP_TOL_M = 1e-6  # [m]
HAND_TOL_M = 1e-6  # [m]


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    with np.errstate(all="raise"):
        yield


def test_ecef_round_trip() -> None:
    rng = np.random.default_rng(0)
    lat = rng.uniform(-89.0, 89.0, 500)
    lon = rng.uniform(-180.0, 180.0, 500)
    h = rng.uniform(-100.0, 15000.0, 500)
    lat2, lon2, h2 = ecef_to_geodetic(geodetic_to_ecef(lat, lon, h))
    # 1e-11 deg of latitude is about 1 um on the ground.
    np.testing.assert_allclose(lat2, lat, atol=1e-11)
    np.testing.assert_allclose(lon2, lon, atol=1e-11)
    np.testing.assert_allclose(h2, h, atol=ROUND_TRIP_TOL_M)


def test_ned_round_trip_at_50_km() -> None:
    frame = LocalFrame(37.62, -122.38, 3000.0)
    rng = np.random.default_rng(1)
    ned = rng.uniform(-50_000.0, 50_000.0, (2000, 3))
    ned[:, 2] = rng.uniform(-9000.0, 2500.0, 2000)
    lat, lon, h = frame.ned_to_geodetic(ned)
    back = frame.geodetic_to_ned(lat, lon, h)
    assert np.max(np.abs(back - ned)) < ROUND_TRIP_TOL_M


def test_origin_maps_to_zero() -> None:
    frame = LocalFrame(37.62, -122.38, 3000.0)
    np.testing.assert_allclose(frame.geodetic_to_ned(37.62, -122.38, 3000.0), 0.0, atol=1e-9)


def test_hand_computed_point_on_the_equator() -> None:
    """Origin (0, 0, 0): the point 1 deg east on the ellipsoid is a sin(1 deg) east."""
    frame = LocalFrame(0.0, 0.0, 0.0)
    ned = frame.geodetic_to_ned(0.0, 1.0, 0.0)
    east = WGS84_A_M * math.sin(math.radians(1.0))  # 111 313.84 m
    np.testing.assert_allclose(ned, [0.0, east, 0.0], atol=HAND_TOL_M)
    # Altitude only moves z, never north/east (flight levels stay flat).
    high = frame.geodetic_to_ned(0.0, 1.0, 10_000.0)
    np.testing.assert_allclose(high, [0.0, east, -10_000.0], atol=HAND_TOL_M)


def test_hand_computed_point_on_the_meridian() -> None:
    """Origin on the equator: a point at latitude L is N(L)(1 - e^2) sin L north."""
    frame = LocalFrame(0.0, 0.0, 500.0)
    lat = math.radians(0.5)
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2.0 - f)
    n_l = a / math.sqrt(1.0 - e2 * math.sin(lat) ** 2)
    north = n_l * (1.0 - e2) * math.sin(lat)
    ned = frame.geodetic_to_ned(0.5, 0.0, 1500.0)
    np.testing.assert_allclose(ned, [north, 0.0, -1000.0], atol=HAND_TOL_M)


def test_tangent_plane_is_better_than_flat_earth_at_50_km() -> None:
    """At 50 km the exact plane differs from the fixed-cos(lat0) flat earth by ~0.8 %."""
    frame = LocalFrame(37.62, -122.38, 0.0)
    _, lon, _ = frame.ned_to_geodetic(np.array([0.0, 50_000.0, 0.0]))
    r_m = 6371000.0
    flat_east = math.radians(float(lon) + 122.38) * r_m * math.cos(math.radians(37.62))
    assert 0.001 < abs(flat_east - 50_000.0) / 50_000.0 < 0.02


def test_fast_frame_matches_vectorised_frame() -> None:
    frame = LocalFrame(47.0, 8.5, 1500.0)
    fast = FastLocalFrame(frame)
    rng = np.random.default_rng(2)
    for _ in range(50):
        lat = 47.0 + rng.uniform(-0.5, 0.5)
        lon = 8.5 + rng.uniform(-0.5, 0.5)
        h = rng.uniform(0.0, 10_000.0)
        np.testing.assert_allclose(
            fast.geodetic_to_ned(lat, lon, h), frame.geodetic_to_ned(lat, lon, h), atol=1e-8
        )
