"""BlueSky's value syntax and units, checked against BlueSky's own functions; heading frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bluesky.tools import aero, misc  # the extra `bluesky` (make test installs it): no skip

from atm_dnf.geodesy import LocalFrame, geodetic_to_ecef
from atm_dnf.interop import bluesky_units as units
from atm_dnf.interop.frames import azimuth_rad, ned_rotation, true_heading_deg
from atm_dnf.interop.scn_text import (
    ScnValueError,
    format_time,
    parse_altitude_m,
    parse_lat_deg,
    parse_line,
    parse_lon_deg,
    parse_speed,
)

REL_TOL = 1e-12  # same formulas, same constants: agreement to rounding
HEADING_TOL_DEG = 1e-6  # the analytic heading against a 1 m finite difference


@pytest.mark.parametrize("text", ["FL300", "FL090", "FL45", "31000", "4500.5", "0", "-200"])
def test_altitudes_read_as_bluesky_reads_them(text: str) -> None:
    assert parse_altitude_m(text) == pytest.approx(misc.txt2alt(text), rel=REL_TOL, abs=1e-12)


@pytest.mark.parametrize("text", ["M0.78", "M.78", "M78", ".78", "0.78", "250", "280.5", "100"])
def test_speeds_read_as_bluesky_reads_them(text: str) -> None:
    kind, value = parse_speed(text)
    expected = misc.txt2spd(text)
    assert kind == ("mach" if 0.1 < expected < units.CASMACH_THRESHOLD_MPS else "cas")
    assert value == pytest.approx(expected, rel=REL_TOL)


@pytest.mark.parametrize("text", ["52.1", "-33.95", "N52'14'13.5", "S33'57'", "N52"])
def test_latitudes_read_as_bluesky_reads_them(text: str) -> None:
    assert parse_lat_deg(text) == pytest.approx(misc.txt2lat(text), rel=REL_TOL)


@pytest.mark.parametrize("text", ["4.6", "-122.38", "E004'45'30", "W002.5", "W122'22'48"])
def test_longitudes_read_as_bluesky_reads_them(text: str) -> None:
    assert parse_lon_deg(text) == pytest.approx(misc.txt2lon(text), rel=REL_TOL)


@pytest.mark.parametrize("h_m", [0.0, 1500.0, 9144.0, 11000.0, 12500.0])
def test_speed_conversions_are_bluesky_s(h_m: float) -> None:
    for tas in (50.0, 150.0, 230.0, 260.0):
        assert units.tas_to_cas(tas, h_m) == pytest.approx(
            float(aero.vtas2cas(tas, h_m)), rel=REL_TOL
        )
        cas = units.tas_to_cas(tas, h_m)
        assert units.cas_to_tas(cas, h_m) == pytest.approx(tas, rel=REL_TOL)
    assert units.mach_to_tas(0.78, h_m) == pytest.approx(
        float(aero.vmach2tas(0.78, h_m)), rel=REL_TOL
    )
    assert units.BLUESKY_KT_MPS == aero.kts


def test_bad_values_say_what_was_expected() -> None:
    with pytest.raises(ScnValueError, match="altitude"):
        parse_altitude_m("high")
    with pytest.raises(ScnValueError, match="speed"):
        parse_speed("fast")
    with pytest.raises(ScnValueError, match="latitude"):
        parse_lat_deg("95")
    with pytest.raises(ScnValueError, match="HH:MM:SS"):
        parse_line("CRE KL1 B738", 3)


def test_time_stamps_round_trip() -> None:
    for t in (0.0, 59.99, 3600.5, 86399.0):
        cmd = parse_line(f"{format_time(t)}>HOLD", 1)
        assert cmd.time_s == pytest.approx(t, abs=0.005)


def test_headings_and_azimuths_are_inverse_and_match_a_finite_difference() -> None:
    rng = np.random.default_rng(14)
    frame = LocalFrame(47.0, 8.0, 9144.0)
    for _ in range(50):
        north, east = rng.uniform(-80_000.0, 80_000.0, size=2)
        az = rng.uniform(-math.pi, math.pi)
        point = np.array([north, east, 0.0])
        lat, lon, _ = (float(v) for v in frame.ned_to_geodetic(point))
        heading = true_heading_deg(frame, lat, lon, az)
        back = azimuth_rad(frame, lat, lon, heading)
        assert abs((back - az + math.pi) % (2 * math.pi) - math.pi) < 1e-12
        step = np.array([math.cos(az), math.sin(az), 0.0])
        lat2, lon2, _ = (float(v) for v in frame.ned_to_geodetic(point + step))
        v = geodetic_to_ecef(lat2, lon2, 0.0) - geodetic_to_ecef(lat, lon, 0.0)
        rot = ned_rotation(lat, lon)
        numeric = math.degrees(math.atan2(rot[1] @ v, rot[0] @ v)) % 360.0
        assert abs((heading - numeric + 180.0) % 360.0 - 180.0) < HEADING_TOL_DEG
