"""Each MAVLink field conversion: round trip within half an LSB, signs, limits."""

from __future__ import annotations

import numpy as np
import pytest

from atm_dnf.surveillance import fields as f

RNG_SEED = 20240401
N_SAMPLES = 20_000
FLOAT_SLACK = 1e-9  # relative slack on top of half an LSB (float64 scaling error)


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


def _rng() -> np.random.Generator:
    return np.random.default_rng(RNG_SEED)


@pytest.mark.parametrize(
    ("encode", "decode", "lo", "hi", "half_lsb"),
    [
        (f.lat_to_dege7, f.dege7_to_deg, -90.0, 90.0, 0.5e-7),
        (f.lon_to_dege7, f.dege7_to_deg, -180.0, 179.9999999, 0.5e-7),
        (f.m_to_mm, f.mm_to_m, -1000.0, 20_000.0, 0.5e-3),
        (f.speed_to_cmps_u16, f.cmps_to_mps, 0.0, 655.35, 0.5e-2),
        (f.velocity_to_cmps_i16, f.cmps_to_mps, -327.68, 327.67, 0.5e-2),
        (f.adsb_ver_velocity, f.adsb_ver_velocity_to_down, -327.67, 327.68, 0.5e-2),
        (f.gpi_vz, f.gpi_vz_to_down, -327.68, 327.67, 0.5e-2),
    ],
)
def test_round_trip_within_half_lsb(encode, decode, lo, hi, half_lsb):
    x = _rng().uniform(lo, hi, N_SAMPLES)
    q = encode(x)
    assert not q.saturated.any()
    err = np.abs(decode(q.value) - x)
    assert err.max() <= half_lsb * (1.0 + FLOAT_SLACK) + abs(hi) * 1e-15


def test_heading_round_trip_and_wrap():
    az = _rng().uniform(-4 * np.pi, 4 * np.pi, N_SAMPLES)
    cdeg = f.azimuth_to_cdeg(az)
    assert cdeg.min() >= 0 and cdeg.max() <= 35999
    back = f.cdeg_to_azimuth(cdeg)
    err = np.abs(np.angle(np.exp(1j * (back - az))))
    assert err.max() <= np.radians(0.005) * (1 + FLOAT_SLACK)
    assert np.all((back > -np.pi) & (back <= np.pi))
    assert f.azimuth_to_cdeg(np.radians(359.996)) == 0
    assert f.azimuth_to_cdeg(-np.pi / 2) == 27000
    assert f.azimuth_to_cdeg(np.pi) == 18000
    assert f.cdeg_to_azimuth(18000) == pytest.approx(np.pi)


def test_time_round_trip():
    t = _rng().uniform(0.0, 3600.0, N_SAMPLES)
    assert np.abs(f.ms_to_s(f.s_to_ms_u32(t)) - t).max() <= 0.5e-3 * (1 + FLOAT_SLACK)
    assert f.s_to_ms_u32(2**32 / 1000.0 + 0.001) == 1  # wraps like a uint32


def test_vertical_signs():
    climbing_down_mps = np.array([-2.5])  # NED down velocity of a climbing aircraft
    assert f.adsb_ver_velocity(climbing_down_mps).value[0] == 250  # ADSB: positive UP
    assert f.gpi_vz(climbing_down_mps).value[0] == -250  # GLOBAL_POSITION_INT: positive DOWN
    assert f.adsb_ver_velocity_to_down(250) == pytest.approx(-2.5)
    assert f.gpi_vz_to_down(-250) == pytest.approx(-2.5)


def test_speed_limits_saturate_and_flag():
    q = f.speed_to_cmps_u16(np.array([700.0, 655.35, -1.0, np.nan, np.inf]))
    assert q.value.tolist() == [65535, 65535, 0, 0, 0]
    assert q.saturated.tolist() == [True, False, True, True, True]
    q = f.velocity_to_cmps_i16(np.array([400.0, -400.0, 327.67, -327.68]))
    assert q.value.tolist() == [32767, -32768, 32767, -32768]
    assert q.saturated.tolist() == [True, True, False, False]
    q = f.adsb_ver_velocity(np.array([-400.0, 400.0]))  # climb / descent beyond int16
    assert q.value.tolist() == [32767, -32768]
    assert q.saturated.all()


def test_position_limits():
    assert f.lat_to_dege7(np.array([95.0])).saturated[0]
    assert f.lat_to_dege7(np.array([95.0])).value[0] == 900_000_000
    q = f.lon_to_dege7(np.array([190.0, -190.0, 180.0]))  # wraps, never saturates
    assert q.value.tolist() == [-1_700_000_000, 1_700_000_000, -1_800_000_000]
    assert not q.saturated.any()
    q = f.m_to_mm(np.array([3e6]))
    assert q.saturated[0] and q.value[0] == f.INT32_MAX
    assert f.dege7_valid(900_000_001, 0) == np.False_
    assert f.dege7_valid(0, -1_800_000_000) == np.True_
    assert not f.cdeg_valid(36000) and f.cdeg_valid(35999)


def test_identity_fields():
    assert f.icao_address(1) == f.ICAO_BASE + 1 and f.icao_address(255) < 2**24
    with pytest.raises(ValueError):
        f.icao_address(0)
    assert f.callsign_field("a1-x/very-long") == b"A1 X VER"


def test_saturate_rows_equals_each_quantiser():
    """One quantisation of several fields gives each field's quantiser's values and flags,
    NaN, infinities and out-of-range values included."""
    rng = np.random.default_rng(21)
    x = rng.normal(0.0, 1.0, 64) * rng.choice([1.0, 1e3, 1e6], 64)
    x[:4] = [np.nan, np.inf, -np.inf, 0.0]
    with np.errstate(invalid="ignore"):  # NaN and inf inputs (this module raises on them)
        singles, rows = _singles_and_rows(x)
    n_saturated = 0
    for single, row in zip(singles, rows, strict=True):
        assert np.array_equal(single.value, row.value)
        assert np.array_equal(single.saturated, row.saturated)
        n_saturated += int(row.saturated.sum())
    assert n_saturated > 4


def _singles_and_rows(x):
    singles = [
        f.lat_to_dege7(x / 1e4),
        f.lon_to_dege7(x),
        f.m_to_mm(x * 1e3),
        f.speed_to_cmps_u16(x),
        f.velocity_to_cmps_i16(x),
    ]
    rows = f.saturate_rows(
        [
            (f.lat_scaled(x / 1e4), f.LAT_RANGE),
            (f.lon_scaled(x), f.LON_RANGE),
            (f.mm_scaled(x * 1e3), f.MM_RANGE),
            (f.cmps_scaled(x), f.CMPS_U16_RANGE),
            (f.cmps_scaled(x), f.CMPS_I16_RANGE),
        ]
    )
    return singles, rows


def test_scalar_time_boot_ms_equals_the_array_one():
    """The encoder's scalar time_boot_ms equals s_to_ms_u32, halves (to even) and the
    uint32 wrap included."""
    rng = np.random.default_rng(22)
    times = np.concatenate(
        [rng.uniform(0.0, 5e6, 2000), np.arange(0, 20) * 0.0005, [2**32 / 1e3, 4294967.2955]]
    )
    for t in times.tolist():
        assert f.s_to_ms_u32_scalar(t) == int(f.s_to_ms_u32(t))
