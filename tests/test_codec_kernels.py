"""The compiled codec passes against the numpy code they replaced.

:mod:`atm_dnf.surveillance.geodesy_kernel` (the encoder's inverse geodesy and
quantised fields, the decoder's fields and geodesy),
:mod:`atm_dnf.surveillance.payload_kernel` (the payload fills) and the two passes of
:meth:`ReportStore.derived` (:mod:`atm_dnf.surveillance.track_kernel`). The numpy
references below are the expressions the passes replaced, kept here verbatim. On a
machine whose libm ``sin``, ``cos``, ``hypot`` agree with numpy's (as where the
passes were written) they agree bit for bit; the tests allow the stated float
tolerances, and ask for equal integer fields wherever the reference is not within
``TIE_MARGIN`` of a rounding tie.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import WGS84_A_M, WGS84_E2, LocalFrame
from atm_dnf.state import forward_unit_vector
from atm_dnf.surveillance import fields
from atm_dnf.surveillance.codec import (
    INVERSE_MAX_STEPS,
    INVERSE_TOL_M,
    Broadcaster,
    Identity,
    NedMap,
    ned_to_geodetic,
    position_fields,
)
from atm_dnf.surveillance.geodesy_kernel import adsb_fields, gpi_fields
from atm_dnf.surveillance.report_store import ReportStore

FRAME = LocalFrame(37.62, -122.38, 1500.0)
LAT_TOL_DEG = 1e-12  # [deg] about 0.1 um
POSITION_TOL_M = 1e-9  # [m]
VELOCITY_TOL_MPS = 1e-12  # [m/s]
ANGLE_TOL_RAD = 1e-12  # [rad]
TIE_MARGIN = 1e-6  # [LSB] a reference this close to x.5 may round either way elsewhere


def _reference_inverse(frame: LocalFrame, ned: np.ndarray):
    """codec.ned_to_geodetic as it was in numpy."""
    maps = NedMap(frame)
    h = frame.h0_m - ned[:, 2]
    lat = np.full(len(ned), frame.lat0_deg)
    lon = np.full(len(ned), frame.lon0_deg)
    res = ned[:, :2].copy()
    s = np.sin(np.radians(lat))
    w = np.sqrt(1.0 - WGS84_E2 * s * s)
    n_cos = WGS84_A_M / w * np.cos(np.radians(lat))
    for _ in range(INVERSE_MAX_STEPS):
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / w**3
        lat = lat + np.degrees(res[:, 0] / meridian)
        lon = lon + np.degrees(res[:, 1] / n_cos)
        lat_r, lon_r = np.radians(lat), np.radians(lon)
        s, c = np.sin(lat_r), np.cos(lat_r)
        w = np.sqrt(1.0 - WGS84_E2 * s * s)
        n = WGS84_A_M / w
        n_cos = n * c
        ecef = np.stack(
            [n_cos * np.cos(lon_r), n_cos * np.sin(lon_r), n * (1.0 - WGS84_E2) * s], axis=-1
        )
        res = ned[:, :2] - maps.ecef_to_ned(ecef)[:, :2]
        if np.all(np.abs(res) < INVERSE_TOL_M):
            return lat, lon, h
    return frame.ned_to_geodetic(ned)


def _away_from_ties(scaled: np.ndarray) -> np.ndarray:
    return np.abs(np.abs(scaled - np.floor(scaled)) - 0.5) > TIE_MARGIN


@pytest.mark.parametrize("scale_m", [10.0, 5000.0, 60_000.0])
def test_inverse_geodesy_matches_the_numpy_steps(scale_m: float) -> None:
    rng = np.random.default_rng(31)
    ned = rng.normal(0, 1, (4000, 3)) * np.array([scale_m, scale_m, 300.0])
    got = ned_to_geodetic(FRAME, ned)
    ref = _reference_inverse(FRAME, ned)
    np.testing.assert_allclose(got[0], ref[0], rtol=0, atol=LAT_TOL_DEG)
    np.testing.assert_allclose(got[1], ref[1], rtol=0, atol=LAT_TOL_DEG)
    np.testing.assert_array_equal(got[2], ref[2])
    keep = _away_from_ties(ref[0] * fields.DEGE7_PER_DEG)
    assert keep.mean() > 0.99
    np.testing.assert_array_equal(
        fields.lat_to_dege7(got[0]).value[keep], fields.lat_to_dege7(ref[0]).value[keep]
    )


def _field_inputs(rng: np.random.Generator, m: int):
    lat = rng.uniform(-95.0, 95.0, m)
    lon = rng.uniform(-400.0, 400.0, m)
    alt = rng.normal(0, 1, m) * rng.choice([1e3, 1e7], m)  # some beyond int32 mm
    vel = rng.normal(0, 1, (m, 3)) * rng.choice([10.0, 1000.0], (m, 1))
    pos = rng.normal(0, 1, (m, 3)) * rng.choice([1e3, 3e6], (m, 1))
    az = rng.uniform(-10.0, 10.0, m)
    for a in (lat, lon, alt, az):  # non-finite values saturate (and NaN headings give 0)
        a[:3] = (np.nan, np.inf, -np.inf)
    vel[3:6, 2] = (np.nan, np.inf, -np.inf)
    return lat, lon, alt, vel, pos, az


def test_adsb_fields_are_the_quantisers_values() -> None:
    rng = np.random.default_rng(32)
    m = 5000
    lat, lon, alt, vel, _, az = _field_inputs(rng, m)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    out, sat = np.empty((m, 6), dtype=np.int64), np.empty(m, dtype=bool)
    adsb_fields(lat, lon, alt, vel, speed, az, out, sat)
    with np.errstate(invalid="ignore"):  # the references' NaN from inf
        quantised = [
            fields.lat_to_dege7(lat),
            fields.lon_to_dege7(lon),
            fields.m_to_mm(alt),
            fields.speed_to_cmps_u16(speed),
            fields.adsb_ver_velocity(vel[:, 2]),
        ]
        heading = fields.azimuth_to_cdeg(az)
    for column, q in zip((0, 1, 2, 4, 5), quantised, strict=True):
        np.testing.assert_array_equal(out[:, column], q.value)
    np.testing.assert_array_equal(out[:, 3], heading)
    expected = np.logical_or.reduce([q.saturated for q in quantised])
    np.testing.assert_array_equal(sat, expected)
    assert 0 < sat.sum() < m


def test_gpi_fields_are_the_quantisers_values() -> None:
    rng = np.random.default_rng(33)
    m = 5000
    lat, lon, alt, vel, pos, az = _field_inputs(rng, m)
    out, sat = np.empty((m, 8), dtype=np.int64), np.empty(m, dtype=bool)
    gpi_fields(lat, lon, alt, pos, vel, az, out, sat)
    with np.errstate(invalid="ignore"):  # the references' NaN from inf
        quantised = [
            fields.lat_to_dege7(lat),
            fields.lon_to_dege7(lon),
            fields.m_to_mm(alt),
            fields.m_to_mm(-pos[:, 2]),
            *(fields.velocity_to_cmps_i16(vel[:, c]) for c in range(3)),
        ]
        heading = fields.azimuth_to_cdeg(az)
    for column, q in enumerate(quantised):
        np.testing.assert_array_equal(out[:, column], q.value)
    np.testing.assert_array_equal(out[:, 7], heading)
    np.testing.assert_array_equal(sat, np.logical_or.reduce([q.saturated for q in quantised]))


def _reference_position_fields(a: np.ndarray, g: np.ndarray, frame: LocalFrame):
    """codec.position_fields' geodesy and velocities as they were in numpy."""
    both = np.concatenate([a[:, :3], g[:, :3]])
    ned = frame.geodetic_to_ned(
        fields.dege7_to_deg(both[:, 0]), fields.dege7_to_deg(both[:, 1]), fields.mm_to_m(both[:, 2])
    )
    flags = a[:, 6]
    ok_a = ((flags & 0b11) == 0b11) & fields.cdeg_valid(a[:, 3])
    need_v = common.ADSB_FLAGS_VALID_VELOCITY | common.ADSB_FLAGS_VALID_HEADING
    vel = np.zeros((len(both), 3))
    speed = np.where((flags & need_v) == need_v, fields.cmps_to_mps(a[:, 4]), 0.0)
    course = fields.cdeg_to_azimuth(np.where(ok_a, a[:, 3], 0))
    n_a = len(a)
    vel[:n_a, 0] = speed * np.cos(course)
    vel[:n_a, 1] = speed * np.sin(course)
    has_v = (flags & common.ADSB_FLAGS_VERTICAL_VELOCITY_VALID) != 0
    vel[:n_a, 2] = np.where(has_v, fields.adsb_ver_velocity_to_down(a[:, 5]), 0.0)
    vel[n_a:] = np.column_stack([fields.cmps_to_mps(g[:, c]) for c in (4, 5, 6)])
    return ned, vel


def test_decoded_fields_match_the_numpy_geodesy() -> None:
    rng = np.random.default_rng(34)
    n_a, n_g = 3000, 2000
    lat = rng.integers(-900_000_000, 900_000_001, n_a + n_g)
    lon = rng.integers(-1_800_000_000, 1_800_000_001, n_a + n_g)
    alt = rng.integers(-(2**31), 2**31, n_a + n_g)
    a = np.column_stack(
        [
            lat[:n_a],
            lon[:n_a],
            alt[:n_a],
            rng.integers(0, 40000, n_a),
            rng.integers(0, 2**16, n_a),
            rng.integers(-(2**15), 2**15, n_a),
            rng.integers(0, 2**9, n_a),
        ]
    ).astype(np.int64)
    g = np.column_stack(
        [
            lat[n_a:],
            lon[n_a:],
            alt[n_a:],
            rng.integers(0, 36000, n_g),
            *(rng.integers(-(2**15), 2**15, n_g) for _ in range(3)),
            rng.integers(0, 2**32, n_g),
        ]
    ).astype(np.int64)
    got = position_fields(a, g, FRAME)
    ned, vel = _reference_position_fields(a, g, FRAME)
    np.testing.assert_allclose(got.position_m, ned, rtol=0, atol=POSITION_TOL_M * 1e4)
    near = np.abs(ned[:, :2]).max(axis=1) < 100e3  # within 100 km: the frame's use
    np.testing.assert_allclose(got.position_m[near], ned[near], rtol=0, atol=POSITION_TOL_M)
    np.testing.assert_array_equal(got.position_m[:, 2], ned[:, 2])
    np.testing.assert_allclose(got.velocity_mps, vel, rtol=0, atol=VELOCITY_TOL_MPS)


def _reference_derived(store: ReportStore):
    """ReportStore.derived as it was in numpy: (orientation, signed speed, velocity)."""
    v = store.velocity_mps
    speed = np.sqrt(np.add.reduce(v * v, axis=-1))
    att = store.attitude_rad
    fwd = forward_unit_vector(att[..., 1], att[..., 2])
    backwards = store.has_attitude & (speed > 0.0) & (np.add.reduce(fwd * v, axis=-1) < 0.0)
    d = np.where(backwards[..., None], -v, v)
    elevation = np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    azimuth = np.arctan2(d[..., 1], d[..., 0])
    still = speed == 0.0
    elevation = np.where(still, np.where(store.has_attitude, att[..., 1], 0.0), elevation)
    azimuth = np.where(still, np.where(store.has_attitude, att[..., 2], 0.0), azimuth)
    bank = np.where(store.has_attitude, att[..., 0], 0.0)
    orientation = np.stack([bank, elevation, azimuth], axis=-1)
    signed = np.where(backwards, -speed, speed)
    return orientation, signed, signed[..., None] * forward_unit_vector(elevation, azimuth)


def test_derived_tracks_match_the_numpy_expressions() -> None:
    """Random stores with backwards flight, zero velocities and missing attitudes."""
    rng = np.random.default_rng(35)
    store = ReportStore(range(1, 17), range(16), n_foreign=2)
    shape = store.has_attitude.shape
    for _ in range(20):
        store.velocity_mps[:] = rng.normal(0, 50, (*shape, 3))
        store.velocity_mps[rng.random(shape) < 0.1] = 0.0
        store.attitude_rad[:] = rng.uniform(-np.pi, np.pi, (*shape, 3))
        store.has_attitude[:] = rng.random(shape) < 0.8
        store.version += 1
        got = store.derived()
        ref = _reference_derived(store)
        assert (got[1] < 0).any() and (got[1] == 0).any()
        for g, r, tol in zip(
            got, ref, (ANGLE_TOL_RAD, VELOCITY_TOL_MPS, VELOCITY_TOL_MPS), strict=True
        ):
            np.testing.assert_allclose(g, r, rtol=0, atol=tol)
        assert store.derived()[0] is got[0]  # cached per version


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e39])
def test_an_attitude_float32_refuses_goes_to_pymavlink(bad: float) -> None:
    """The payload fill refuses what struct.pack refuses; pymavlink packs the datagrams
    then (NaN and inf), or raises as before (beyond float32)."""
    ids = [Identity.for_aircraft(s, f"AC{s}") for s in (1, 2)]
    fast, reference = Broadcaster(ids, FRAME), Broadcaster(ids, FRAME)
    reference.packs_as_arrays = False
    pos, vel = np.array([[10.0, 20.0, -30.0]] * 2), np.array([[40.0, 5.0, 1.0]] * 2)
    att = np.array([[0.1, 0.0, 1.0], [0.2, bad, 0.5]])
    if np.isfinite(bad):
        with pytest.raises(Exception):  # noqa: B017 - struct.error from pymavlink's pack
            fast.encode(1.0, [0, 1], pos, vel, att)
        return
    assert fast.encode(1.0, [0, 1], pos, vel, att) == reference.encode(1.0, [0, 1], pos, vel, att)


def test_link_codes_are_the_numpy_masks() -> None:
    """channel.link_codes against the masked assignments it replaced, later rules winning."""
    from atm_dnf.surveillance.channel import (
        BLOCKED,
        DELIVERED,
        LOST,
        NOT_LISTENING,
        OUT_OF_RANGE,
        link_codes,
    )

    rng = np.random.default_rng(36)
    n = 17
    seen: set[int] = set()
    for _ in range(50):
        u_loss = rng.random((n, n))
        burst = rng.random((n, n)) < 0.1
        far = rng.random((n, n)) < 0.1
        mask = rng.random((n, n)) > 0.1
        sending, listening = rng.random(n) > 0.2, rng.random(n) > 0.2
        code = np.full((n, n), DELIVERED, dtype=np.int8)
        code[(u_loss < 0.3) | burst] = LOST
        code[far] = OUT_OF_RANGE
        code[~mask] = BLOCKED
        idle = ~(sending[:, None] & listening[None, :])
        np.fill_diagonal(idle, True)
        code[idle] = NOT_LISTENING
        got = np.empty((n, n), dtype=np.int8)
        link_codes(u_loss, 0.3, burst, far, mask, sending, listening, got)
        np.testing.assert_array_equal(got, code)
        seen |= set(np.unique(got).tolist())
    assert seen == {DELIVERED, LOST, OUT_OF_RANGE, BLOCKED, NOT_LISTENING}


def test_row_sum_is_numpys_pairwise_sum_bit_for_bit() -> None:
    """track_kernel.row_sum (the track-age sums) equals ndarray.sum(axis=1) exactly, for
    every row length up to MAX_PAIRWISE_ROW (numpy's summation order is its own code, not
    the platform's libm: exact on every machine)."""
    from atm_dnf.surveillance.track_kernel import MAX_PAIRWISE_ROW, row_sum

    rng = np.random.default_rng(37)
    lengths = [*range(1, 300), 455, 513, 777, MAX_PAIRWISE_ROW]
    for n in lengths:
        x = rng.exponential(1.0, (3, n)) * rng.choice([0.0, 1.0, 1e-3, 1e5], (3, n))
        got = np.array([row_sum(x, r) for r in range(3)])
        np.testing.assert_array_equal(got, x.sum(axis=1), err_msg=f"row length {n}")


def test_fleet_slot_tables_are_the_lookups() -> None:
    """ReportStore.fleet_slots (the fleet check's table) equals fleet_slot / expected_icao
    for every system id, -1 outside the fleet."""
    store = ReportStore([3, 7, 1, 199], range(4), n_foreign=1)
    ids = np.arange(256)
    slots, icao = store.fleet_slots(ids)
    for sid in range(256):
        k = store.fleet_slot(sid)
        assert slots[sid] == (-1 if k is None else k)
        assert icao[sid] == (-1 if k is None else store.expected_icao(sid))


def test_track_tables_share_one_read_only_radius_table() -> None:
    """The radius table handed to every planner tick is the same read-only array (no copy
    per tick): a consumer cannot change the next tick's radii."""
    from atm_dnf.scenario.model import SurveillanceSettings
    from atm_dnf.state import FleetState
    from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

    radius = np.array([50.0, 60.0, 70.0])
    sv = MavlinkSurveillance(
        SurveillanceSettings(kind="mavlink"),
        agent_ids=["A", "B", "C"],
        radius_m=radius,
        frame=FRAME,
        physics_hz=120,
    )
    truth = FleetState(
        np.array([[0.0, 0.0, 0.0], [500.0, 0.0, 0.0], [0.0, 500.0, 0.0]]),
        np.zeros((3, 3)),
        np.full(3, 30.0),
    )
    sv.reset(truth, 0.0)
    first, second = sv.tracks(0.0), sv.tracks(0.1)
    assert first.radius_m is second.radius_m
    assert not first.radius_m.flags.writeable
    np.testing.assert_array_equal(first.radius_m, np.broadcast_to(radius, (3, 3)))
    with pytest.raises(ValueError):
        first.radius_m[0, 0] = 1.0
