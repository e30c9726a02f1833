"""ATTITUDE's rate fields carry the flight model's body rates, through real pymavlink bytes.

JSBSim: the decoded rollspeed, pitchspeed, yawspeed equal the FDM's p, q, r at the
broadcast instant. Kinematic: the body rates of a constant turn are the analytic ones,
and the 3-2-1 kinematic relation agrees with the angular velocity of the rotation
matrices (scipy's Rotation) along a manoeuvre.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common
from scipy.spatial.transform import Rotation

from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.profiles import envelope_of_profiles, load_profile
from atm_dnf.scenario.model import SurveillanceSettings
from atm_dnf.state import Commands, FleetState, body_rates_from_euler_rates
from atm_dnf.surveillance.codec import ADSB_VEHICLE, Broadcaster, Identity
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance
from atm_dnf.surveillance.traffic_log import split_tlog

FRAME = LocalFrame(37.62, -122.38, 1500.0)
FLOAT32_EPS = float(np.finfo(np.float32).eps)  # ATTITUDE's fields are float32 on the wire
RATE_ATOL_RADPS = 1e-12  # [rad/s] float64 arithmetic of the kinematic relation
FINITE_DIFF_ATOL_RADPS = 1e-6  # [rad/s] central difference of rotations over 1e-4 s
PHYSICS_HZ = 120
BROADCAST_HZ = 2.0


def _float32_tol(x: np.ndarray) -> np.ndarray:
    """Half an ulp of float32 at |x| (the rounding of the field), plus subnormal slack."""
    return 0.5 * FLOAT32_EPS * np.abs(x) + 1e-38


def _decoded_attitudes(tlog: bytes) -> dict[int, list[tuple[float, float, float, float]]]:
    """Per system id: (t_s, rollspeed, pitchspeed, yawspeed) of every ATTITUDE in the tlog."""
    parser = common.MAVLink(None)
    out: dict[int, list[tuple[float, float, float, float]]] = {}
    for _, packet in split_tlog(tlog):
        msg = parser.decode(bytearray(packet))
        if msg.get_type() == "ATTITUDE":
            out.setdefault(msg.get_srcSystem(), []).append(
                (msg.time_boot_ms / 1000.0, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            )
    return out


def _surveillance(n: int) -> MavlinkSurveillance:
    return MavlinkSurveillance(
        SurveillanceSettings(kind="mavlink", rate_hz=BROADCAST_HZ),
        agent_ids=[f"A{k + 1}" for k in range(n)],
        radius_m=np.full(n, 50.0),
        frame=FRAME,
        physics_hz=PHYSICS_HZ,
    )


def test_jsbsim_body_rates_round_trip_through_attitude_in_a_steady_turn():
    """Two c172p in a steady climbing turn: every broadcast's decoded rates equal JSBSim's
    velocities/p,q,r-rad_sec at that instant to float32 rounding."""
    profiles = [load_profile("c172p")] * 2
    model = JSBSimModel(profiles, FRAME, envelope_of_profiles(profiles))
    start = FleetState(
        np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, -100.0]]), np.zeros((2, 3)), np.full(2, 50.0)
    )
    turn = Commands(np.full(2, 50.0), np.array([[0.0, 0.005, 0.08], [0.0, 0.0, -0.06]]))
    truth = model.reset(start)
    sv = _surveillance(2)
    sv.reset(truth, 0.0)
    fdm_rates: dict[float, np.ndarray] = {}
    period = round(PHYSICS_HZ / BROADCAST_HZ)
    for tick in range(1, 30 * PHYSICS_HZ + 1):
        truth = model.step(turn, 1.0 / PHYSICS_HZ)
        t = tick / PHYSICS_HZ
        sv.update(tick, t, truth)
        if tick % period == 0:
            fdm_rates[round(t, 3)] = np.array(
                [[ac.fdm[f"velocities/{axis}-rad_sec"] for axis in "pqr"] for ac in model.aircraft]
            )
    decoded = _decoded_attitudes(sv.tlog_bytes())
    compared = 0
    for k in range(2):
        for t, *rates in decoded[k + 1]:
            if t in fdm_rates:
                expected = fdm_rates[t][k]
                assert np.all(np.abs(np.array(rates) - expected) <= _float32_tol(expected))
                compared += 1
    assert compared == 2 * 60  # every broadcast after t = 0
    last = fdm_rates[30.0]
    assert abs(last[0, 2]) > 0.03 and abs(last[1, 2]) > 0.03  # [rad/s] really turning


def test_kinematic_constant_turn_has_the_analytic_body_rates():
    """Bank phi0 and elevation theta0 held, azimuth rate w: (p, q, r) = (-w sin theta0,
    w sin phi0 cos theta0, w cos phi0 cos theta0), in the state and on the wire."""
    phi0, theta0, w = 0.3, 0.1, 0.2  # [rad], [rad], [rad/s]
    model = KinematicModel(1)
    state = model.reset(FleetState(np.zeros((1, 3)), np.array([[phi0, theta0, 0.0]]), np.ones(1)))
    np.testing.assert_array_equal(state.body_rates(), np.zeros((1, 3)))
    cmd = Commands(np.full(1, 50.0), np.array([[0.0, 0.0, w]]))
    coder = Broadcaster([Identity.for_aircraft(1, "A1")], FRAME, ADSB_VEHICLE)
    analytic = np.array(
        [-w * np.sin(theta0), w * np.sin(phi0) * np.cos(theta0), w * np.cos(phi0) * np.cos(theta0)]
    )
    n_steps = 240
    for _ in range(n_steps):
        state = model.step(cmd, 1.0 / PHYSICS_HZ)
        rates = state.body_rates()
        assert rates is not None
        np.testing.assert_allclose(rates[0], analytic, rtol=0, atol=RATE_ATOL_RADPS)
    d = coder.encode(
        n_steps / PHYSICS_HZ,
        [0],
        state.position_m,
        state.velocity_mps,
        state.orientation_rad,
        state.body_rates(),
    )[0]
    att = common.MAVLink(None).parse_buffer(d.data)[0]
    got = np.array([att.rollspeed, att.pitchspeed, att.yawspeed])
    assert np.all(np.abs(got - analytic) <= _float32_tol(analytic) + RATE_ATOL_RADPS)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_body_rates_equal_the_angular_velocity_of_the_attitude(seed):
    """The 3-2-1 relation against scipy: (bank, elevation, azimuth) as intrinsic ZYX angles
    (psi, theta, phi); the body angular velocity from a central difference of rotations."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-1.2, 1.2, (8, 3))  # (bank, elevation, azimuth) [rad]
    rates = rng.normal(0.0, 0.5, (8, 3))  # their rates [rad/s]
    h = 1e-4  # [s]

    def rotation(a: np.ndarray) -> Rotation:
        return Rotation.from_euler("ZYX", a[:, ::-1])  # body -> NED

    before, after = rotation(angles - h * rates), rotation(angles + h * rates)
    omega_body = (before.inv() * after).as_rotvec() / (2.0 * h)
    np.testing.assert_allclose(
        body_rates_from_euler_rates(angles, rates), omega_body, rtol=0, atol=FINITE_DIFF_ATOL_RADPS
    )
    # the forward axis of that rotation is eq. (1)'s J(elevation, azimuth)
    forward = rotation(angles).apply(np.array([1.0, 0.0, 0.0]))
    el, az = angles[:, 1], angles[:, 2]
    j = np.column_stack([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), -np.sin(el)])
    np.testing.assert_allclose(forward, j, rtol=0, atol=1e-12)


def test_state_without_body_rates_sends_the_rates_of_the_sent_angles():
    """A FleetState without body rates (an intruder's claim) keeps the derived rates."""
    sv = _surveillance(2)
    att = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    sv.reset(FleetState(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]), att, np.ones(2)), 0.0)
    turned = att + np.array([[0.0, 0.0, 0.1], [0.0, 0.05, 0.0]])
    sv.update(
        60, 0.5, FleetState(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]), turned, np.ones(2))
    )
    decoded = _decoded_attitudes(sv.tlog_bytes())
    np.testing.assert_allclose(decoded[1][1][1:], [0.0, 0.0, 0.2], rtol=FLOAT32_EPS, atol=1e-7)
    np.testing.assert_allclose(decoded[2][1][1:], [0.0, 0.1, 0.0], rtol=FLOAT32_EPS, atol=1e-7)
