"""State -> MAVLink bytes -> Report: quantisation bounds, signs on the wire, identity."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import LocalFrame
from atm_dnf.surveillance import fields
from atm_dnf.surveillance.codec import (
    ADSB_VEHICLE,
    GLOBAL_POSITION_INT,
    Broadcaster,
    Identity,
    interpret,
    merge_reports,
    position_quantisation_bound_m,
)
from atm_dnf.surveillance.report_store import ReportStore
from atm_dnf.surveillance.signing import SecureMAVLink

FRAME = LocalFrame(37.62, -122.38, 3000.0)
GEODESY_SLACK_M = 1e-6  # [m] exactness of the geodesy round trip on top of quantisation
VEL_HALF_LSB = 0.005  # [m/s]
F32_REL = 2.0**-23  # float32 relative resolution (ATTITUDE angles)
N = 64


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


def _states(scale_m: float, speed_mps: float, seed: int = 7):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-scale_m, scale_m, (N, 3))
    vel = rng.uniform(-speed_mps, speed_mps, (N, 3))
    att = np.column_stack(
        [rng.uniform(-1, 1, N), rng.uniform(-1.4, 1.4, N), rng.uniform(-np.pi, np.pi, N)]
    )
    return pos, vel, att


def _round_trip(message: str, pos, vel, att, t_s=12.3456):
    ids = [Identity.for_aircraft(k + 1, f"A{k + 1}") for k in range(N)]
    datagrams = Broadcaster(ids, FRAME, message).encode(t_s, range(N), pos, vel, att)
    rx = SecureMAVLink()
    batches = []
    for d in datagrams:
        msgs, rejections = rx.parse_datagram(d.data)
        assert rejections == []
        batches.append(msgs)
    reports, bad = interpret(batches, FRAME)
    assert all(b == [] for b in bad)
    return datagrams, batches, [merge_reports(r, 99.0)[0] for r in reports]


@pytest.mark.parametrize("message", [ADSB_VEHICLE, GLOBAL_POSITION_INT])
@pytest.mark.parametrize(
    ("scale_m", "speed_mps"),
    [(1.0, 2.0), (30_000.0, 250.0)],  # paper world (radius 1 m) and an airspace
    ids=["paper-world", "airspace"],
)
def test_position_velocity_attitude_within_quantisation(message, scale_m, speed_mps):
    pos, vel, att = _states(scale_m, speed_mps)
    _, _, updates = _round_trip(message, pos, vel, att)
    bound = position_quantisation_bound_m(FRAME.lat0_deg) + GEODESY_SLACK_M
    got_pos = np.array([u.position_m for u in updates])
    assert np.all(np.abs(got_pos - pos) <= bound)
    got_vel = np.array([u.velocity_mps for u in updates])
    if message == GLOBAL_POSITION_INT:
        vel_bound = np.full(3, VEL_HALF_LSB)
    else:  # speed and course quantised separately: |dv_h| <= 0.005 + |v_h| * 0.005 deg
        vh = np.hypot(vel[:, 0], vel[:, 1])[:, None]
        vel_bound = np.concatenate(
            [
                np.repeat(VEL_HALF_LSB + vh * np.radians(0.005), 2, axis=1),
                np.full((N, 1), VEL_HALF_LSB),
            ],
            axis=1,
        )
    assert np.all(np.abs(got_vel - vel) <= vel_bound * (1 + 1e-9))
    got_att = np.array([u.attitude_rad for u in updates])
    assert np.all(np.abs(got_att - att) <= np.abs(att) * F32_REL + 1e-12)
    t_pos = np.array([u.t_position_s for u in updates])
    assert np.all(np.abs(t_pos - 12.3456) <= 0.5e-3)


def test_paper_world_bound_is_about_a_centimetre():
    b = position_quantisation_bound_m(37.62)
    assert 0.0055 < b[0] < 0.0056 and 0.0044 < b[1] < 0.0045 and b[2] == 0.0005
    # stated bound on the 3D error of a decoded position at the default origin
    assert np.linalg.norm(b) < 0.0072  # [m] = 0.72 % of the paper world radius


def test_vertical_signs_on_the_wire():
    climb = np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 0.0, -3.0]]), np.zeros((1, 3))
    for message, field, sign in [
        (ADSB_VEHICLE, "ver_velocity", +1),
        (GLOBAL_POSITION_INT, "vz", -1),
    ]:
        d = Broadcaster([Identity.for_aircraft(1, "A1")], FRAME, message).encode(0.0, [0], *climb)[
            0
        ]
        msgs = common.MAVLink(None).parse_buffer(d.data)
        pos_msg = next(m for m in msgs if m.get_type() == message)
        assert getattr(pos_msg, field) == sign * 300  # ADSB up-positive, GPI down-positive
        _, _, updates = _round_trip(
            message, np.zeros((N, 3)), np.tile(climb[1], (N, 1)), np.zeros((N, 3))
        )
        assert updates[0].velocity_mps[2] == pytest.approx(
            -3.0
        )  # back in NED: climbing = negative down


def test_identity_on_the_wire():
    ident = Identity.for_aircraft(7, "Alpha-7")
    d = Broadcaster([ident], FRAME, ADSB_VEHICLE).encode(
        0.0, [0], np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
    )[0]
    msgs = common.MAVLink(None).parse_buffer(d.data)
    assert [m.get_type() for m in msgs] == ["ATTITUDE", "ADSB_VEHICLE"]
    adsb = msgs[1]
    assert adsb.get_srcSystem() == 7 and adsb.ICAO_address == fields.icao_address(7)
    assert adsb.callsign == "ALPHA 7"
    assert adsb.flags & common.ADSB_FLAGS_SIMULATED
    assert adsb.altitude_type == common.ADSB_ALTITUDE_TYPE_GEOMETRIC
    assert adsb.altitude == 3_000_000  # z = 0 is the origin altitude, in mm


@pytest.mark.parametrize("message", [ADSB_VEHICLE, GLOBAL_POSITION_INT])
def test_speed_beyond_field_range_is_flagged(message):
    ids = [Identity.for_aircraft(1, "A1"), Identity.for_aircraft(2, "A2")]
    vel = np.array([[700.0, 0.0, 0.0], [100.0, 0.0, -400.0]])
    datagrams = Broadcaster(ids, FRAME, message).encode(
        0.0, [0, 1], np.zeros((2, 3)), vel, np.zeros((2, 3))
    )
    assert all(d.saturated for d in datagrams)
    ok = Broadcaster(ids, FRAME, message).encode(
        0.0, [0], np.zeros((1, 3)), np.array([[50.0, 0, 0]]), np.zeros((1, 3))
    )
    assert not ok[0].saturated


def test_backwards_flight_keeps_velocity_and_body_angles():
    """The paper's law may fly backwards: speed < 0 along the body axis."""
    store = ReportStore([1, 2], [0])
    el, az, speed = 0.2, 0.7, -1.5
    j = np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), -np.sin(el)])
    pos, vel, att = np.zeros((N, 3)), np.tile(speed * j, (N, 1)), np.tile([0.1, el, az], (N, 1))
    _, _, updates = _round_trip(GLOBAL_POSITION_INT, pos, vel, att)
    u = updates[1]
    assert u.system_id == 2 and store.apply(0, u) is None
    _, orient, spd, _, valid = store.build(u.t_position_s, dead_reckoning=False, max_age_s=1.0)
    assert valid[0, 1]
    assert spd[0, 1] == pytest.approx(speed, abs=0.01)
    assert orient[0, 1] == pytest.approx([0.1, el, az], abs=0.01)


@pytest.mark.parametrize("scale_m", [1.0, 3_000.0, 50_000.0, 300_000.0])
def test_encoder_inverse_geodesy_matches_the_frame(scale_m):
    """The encoder's fast inverse agrees with LocalFrame.ned_to_geodetic (same forward map)."""
    from atm_dnf.surveillance.codec import INVERSE_TOL_M, ned_to_geodetic

    rng = np.random.default_rng(3)
    ned = rng.normal(0.0, 1.0, (N, 3)) * np.array([scale_m, scale_m, min(scale_m, 3000.0)])
    lat, lon, h = ned_to_geodetic(FRAME, ned)
    assert np.abs(FRAME.geodetic_to_ned(lat, lon, h) - ned).max() <= INVERSE_TOL_M
    ref = FRAME.ned_to_geodetic(ned)
    metres_per_deg = 111_000.0
    assert np.abs(lat - ref[0]).max() * metres_per_deg <= 2 * INVERSE_TOL_M
    assert np.abs(lon - ref[1]).max() * metres_per_deg <= 2 * INVERSE_TOL_M
    assert np.array_equal(h, ref[2])


FLOAT32_REL = 1e-6  # ATTITUDE fields are float32 on the wire


def test_attitude_rates_are_the_angle_rates_between_broadcasts():
    """rollspeed/pitchspeed/yawspeed round-trip the backward difference of the sent angles
    (azimuth wrapped across pi); 0 at a transmitter's first broadcast, never NaN."""
    coder = Broadcaster([Identity.for_aircraft(1, "A1")], FRAME, ADSB_VEHICLE)
    zero = np.zeros((1, 3))
    first = np.array([[0.1, 0.05, 3.1]])
    second = np.array([[0.2, 0.0, -3.1]])  # azimuth crosses pi: +0.083 rad, not -6.2
    sent = [coder.encode(t, [0], zero, zero, att)[0] for t, att in ((1.0, first), (1.5, second))]
    rates = [common.MAVLink(None).parse_buffer(d.data)[0] for d in sent]
    assert (rates[0].rollspeed, rates[0].pitchspeed, rates[0].yawspeed) == (0.0, 0.0, 0.0)
    expected = [0.1 / 0.5, -0.05 / 0.5, (2 * np.pi - 6.2) / 0.5]
    got = [rates[1].rollspeed, rates[1].pitchspeed, rates[1].yawspeed]
    np.testing.assert_allclose(got, expected, rtol=FLOAT32_REL, atol=1e-6)


@pytest.mark.parametrize("scale_m", [1.0, 3_000.0, 300_000.0])
def test_ned_map_is_the_frames_map_bit_for_bit(scale_m):
    """NedMap (constants computed once) gives exactly the bits of LocalFrame.geodetic_to_ned,
    so encoded fields and decoded positions do not depend on which one is used."""
    from atm_dnf.surveillance.codec import NedMap

    rng = np.random.default_rng(11)
    ned = rng.normal(0.0, 1.0, (N, 3)) * np.array([scale_m, scale_m, min(scale_m, 3000.0)])
    lat, lon, h = FRAME.ned_to_geodetic(ned)
    assert np.array_equal(
        NedMap(FRAME).geodetic_to_ned(lat, lon, h), FRAME.geodetic_to_ned(lat, lon, h)
    )


@pytest.mark.parametrize("message", [ADSB_VEHICLE, GLOBAL_POSITION_INT])
def test_plain_unpacking_reads_what_pymavlink_decodes(message):
    """unpack_plain gives pymavlink decode's field values for the broadcast's packets (with
    trimmed trailing zeros too) and refuses, so that pymavlink decides, every packet it does
    not read exactly: signed, corrupted, truncated, MAVLink 1, other message types."""
    from atm_dnf.surveillance.fleet_broadcast import unpack_plain

    pos, vel, att = _states(3000.0, 60.0)
    att[::4] = 0.0  # ATTITUDE payloads trimmed to their timestamp
    rates = np.zeros((N, 3))
    rates[1::2] = 0.3
    ids = [Identity.for_aircraft(k + 1, f"A{k + 1}") for k in range(N)]
    coder = Broadcaster(ids, FRAME, message)
    datagrams = coder.encode(4.0, range(N), pos, vel, att, rates)
    decoder = common.MAVLink(None)
    for packet in (p for d in datagrams for p in d.packets):
        plain = unpack_plain(packet)
        msg = decoder.decode(bytearray(packet))
        assert plain is not None
        assert (plain.system_id, plain.msg_id) == (msg.get_srcSystem(), msg.get_msgId())
        expected = [getattr(msg, name) for name in type(msg).ordered_fieldnames]
        got = [v.rstrip(b"\0").decode() if isinstance(v, bytes) else v for v in plain.values]
        assert got == expected
    packet = datagrams[0].packets[1]
    corrupted = packet[:12] + bytes([packet[12] ^ 1]) + packet[13:]
    signed = SecureMAVLink(1, 1, key=bytes(32), sign_outgoing=True).pack(
        common.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
    )
    mavlink1 = common.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(
        common.MAVLink(None), force_mavlink1=True
    )
    heartbeat = SecureMAVLink(1, 1).pack(common.MAVLink_heartbeat_message(1, 8, 0, 0, 4, 3))
    for bad in (corrupted, packet[:-1], signed, mavlink1, heartbeat, b""):
        assert unpack_plain(bad) is None


def _reference_inverse(frame, ned):
    """The encoder's fixed point written plainly on LocalFrame.geodetic_to_ned."""
    from atm_dnf.geodesy import WGS84_A_M, WGS84_E2
    from atm_dnf.surveillance.codec import INVERSE_MAX_STEPS, INVERSE_TOL_M

    h = frame.h0_m - ned[:, 2]
    lat = np.full(len(ned), frame.lat0_deg)
    lon = np.full(len(ned), frame.lon0_deg)
    res = ned[:, :2].copy()
    for _ in range(INVERSE_MAX_STEPS):
        s = np.sin(np.radians(lat))
        w = np.sqrt(1.0 - WGS84_E2 * s * s)
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / w**3
        prime_cos = WGS84_A_M / w * np.cos(np.radians(lat))
        lat = lat + np.degrees(res[:, 0] / meridian)
        lon = lon + np.degrees(res[:, 1] / prime_cos)
        res = ned[:, :2] - frame.geodetic_to_ned(lat, lon, h)[:, :2]
        if np.all(np.abs(res) < INVERSE_TOL_M):
            break
    return lat, lon, h


@pytest.mark.parametrize("scale_m", [1.0, 3_000.0, 50_000.0])
def test_encoder_inverse_is_the_plain_fixed_point_bit_for_bit(scale_m):
    """Sharing the forward map's terms with the next Jacobian changes no bit of the result
    (the fields, hence the tlog, are those of the plain fixed point)."""
    from atm_dnf.surveillance.codec import ned_to_geodetic

    rng = np.random.default_rng(5)
    ned = rng.normal(0.0, 1.0, (N, 3)) * np.array([scale_m, scale_m, min(scale_m, 3000.0)])
    for got, want in zip(ned_to_geodetic(FRAME, ned), _reference_inverse(FRAME, ned), strict=True):
        assert np.array_equal(got, want)
