"""MavlinkSurveillance end to end on a moving fleet (no planner): tracks, ages, counts,
signing against intruders, decode-once fan-out, the tlog."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import BurstLoss, IntruderSpec, SurveillanceSettings
from atm_dnf.state import Commands, FleetState
from atm_dnf.surveillance.codec import position_quantisation_bound_m
from atm_dnf.surveillance.fleet_broadcast import FleetBroadcast
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

FRAME = LocalFrame(37.62, -122.38, 3000.0)
N = 4
PHYSICS_HZ = 100
BOUND_M = position_quantisation_bound_m(FRAME.lat0_deg) + 1e-6  # [m] per axis
VEL_TOL_MPS = 0.02  # [m/s] quantised velocity at these speeds (0.005 + |v| * 0.005 deg)
BASE = SurveillanceSettings(kind="mavlink", rate_hz=float(PHYSICS_HZ))
AGENT_IDS = [f"A{k + 1}" for k in range(N)]
BATCH_ROUNDING = 1e-9  # [m, rad, m/s] rounding difference between batched and single geodesy
START = np.array([[-30.0, 0.0, 0.0], [30.0, 5.0, -2.0], [0.0, -40.0, 3.0], [5.0, 35.0, -1.0]])


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


def _surveillance(settings: SurveillanceSettings, **kw) -> MavlinkSurveillance:
    return MavlinkSurveillance(
        settings,
        agent_ids=AGENT_IDS,
        radius_m=np.full(N, 2.0),
        frame=FRAME,
        physics_hz=PHYSICS_HZ,
        seed=5,
        **kw,
    )


def _fly(sv: MavlinkSurveillance, n_ticks: int, *, active_until: dict[int, int] | None = None):
    """Fly a gently turning fleet; yield (tick, truth, tracks) at every tick."""
    model = KinematicModel(N)
    truth = model.reset(FleetState(START.copy(), np.zeros((N, 3)), np.full(N, 3.0)))
    sv.reset(truth, 0.0)
    cmd = Commands(np.array([3.0, 4.0, 5.0, 6.0]), np.array([[0.0, 0.01, 0.1]] * N))
    for tick in range(n_ticks + 1):
        if tick > 0:
            truth = model.step(cmd, 1.0 / PHYSICS_HZ)
            if active_until:
                active = truth.active.copy()
                for k, last in active_until.items():
                    active[k] = tick <= last
                truth = FleetState(truth.position_m, truth.orientation_rad, truth.speed_mps, active)
                model._state = truth
        t = tick / PHYSICS_HZ
        sv.update(tick, t, truth)
        yield tick, truth, sv.tracks(t)


def test_perfect_channel_tracks_are_truth_within_quantisation():
    sv = _surveillance(BASE)
    for _, truth, tt in _fly(sv, 300):
        off = ~np.eye(N, dtype=bool)
        assert np.array_equal(tt.valid, off)
        assert np.all(tt.age_s[off] == 0.0)
        err = np.abs(tt.position_m - truth.position_m[None, :, :])
        assert np.all(err[off] <= BOUND_M)
        v_track = tt.speed_mps[..., None] * np.stack(
            [
                np.cos(tt.orientation_rad[..., 2]) * np.cos(tt.orientation_rad[..., 1]),
                np.sin(tt.orientation_rad[..., 2]) * np.cos(tt.orientation_rad[..., 1]),
                -np.sin(tt.orientation_rad[..., 1]),
            ],
            axis=-1,
        )
        assert np.all(np.abs(v_track - truth.velocity_mps[None])[off] <= VEL_TOL_MPS)
    stats = sv.statistics()
    assert all(s.dropped == 0 and s.rejected == 0 for s in stats)
    assert all(s.sent == 2 * 301 for s in stats)  # ATTITUDE + ADSB_VEHICLE per broadcast
    assert all(s.delivered == 2 * 301 * (N - 1) for s in stats)
    assert all(s.mean_track_age_s == 0.0 for s in stats)


@pytest.mark.parametrize("dead_reckoning", [True, False])
def test_latency_ages_tracks_and_dead_reckoning_compensates(dead_reckoning):
    latency = 0.25
    s = replace(BASE, rate_hz=10.0, latency_s=latency, dead_reckoning=dead_reckoning)
    sv = _surveillance(s)
    worst = 0.0
    for tick, truth, tt in _fly(sv, 400):
        if tick < 40:
            continue
        off = ~np.eye(N, dtype=bool)
        assert tt.valid[off].all()
        assert np.all((tt.age_s[off] >= latency - 1e-9) & (tt.age_s[off] <= latency + 0.1 + 1e-9))
        worst = max(
            worst, float(np.linalg.norm(tt.position_m - truth.position_m[None], axis=-1)[off].max())
        )
    if dead_reckoning:
        # straight-line extrapolation over <= 0.35 s of a 0.1 rad/s turn at 6 m/s: 6*0.1*0.35^2/2
        assert worst < 0.04 + 0.01
    else:
        assert worst > 3.0 * 0.25  # a stale track lags by speed x age
    assert sv.statistics()[0].mean_track_age_s == pytest.approx(latency + 0.045, abs=0.01)


def test_silent_aircraft_expires_after_max_age():
    s = replace(BASE, rate_hz=10.0, max_age_s=0.5)
    sv = _surveillance(s)
    expired_at = None
    for tick, _, tt in _fly(sv, 200, active_until={2: 50}):
        if tick <= 50:
            assert tt.valid[0, 2]
        elif not tt.valid[0, 2] and expired_at is None:
            expired_at = tick
    assert expired_at is not None and 50 + 50 <= expired_at <= 50 + 50 + 10
    events = [e for e in sv.drain_events() if e.kind == "track_expired"]
    assert {e.agent for e in events} == {0, 1, 3}
    assert all("A3" in e.detail for e in events)


def test_blocked_link_never_delivers():
    mask = np.ones((N, N), dtype=bool)
    mask[1, 0] = False  # nothing from A2 reaches A1
    sv = _surveillance(replace(BASE, rate_hz=10.0), link_mask=mask)
    for _, _, tt in _fly(sv, 100):
        assert not tt.valid[0, 1] and tt.valid[0, 2] and tt.valid[2, 1]
    st = sv.statistics()
    assert st[0].dropped == 2 * 11 and st[0].delivered == 2 * 11 * 2


def _threat_settings(signing: bool) -> SurveillanceSettings:
    return replace(
        BASE,
        rate_hz=10.0,
        signing=signing,
        key_passphrase="fleet key",
        intruders=(
            IntruderSpec(
                kind="ghost",
                system_id=200,
                position_m=(0.0, 0.0, 0.0),
                velocity_mps=(1.0, 0.0, 0.0),
                rate_hz=5.0,
            ),
            IntruderSpec(
                kind="false_position",
                target="A2",
                offset_m=(50.0, 0.0, 0.0),
                rate_hz=20.0,
                start_s=0.5,
            ),
        ),
    )


def test_without_signing_intruders_are_believed():
    sv = _surveillance(_threat_settings(signing=False))
    spoofed = ghost_seen = 0
    for tick, truth, tt in _fly(sv, 200):
        assert tt.n_tracks == N + 1
        if tt.valid[0, N]:
            ghost_seen += 1
            assert tt.position_m[0, N, 0] == pytest.approx(tick / PHYSICS_HZ, abs=0.25)
        if abs(tt.position_m[0, 1, 0] - truth.position_m[1, 0]) > 40.0:
            spoofed += 1
    assert ghost_seen == 201 and spoofed > 50
    events = sv.drain_events()
    assert "spoof_accepted" in {e.kind for e in events}
    rejected = [e for e in events if e.kind.startswith("rejected")]
    # the only rejections: A2 ignores packets claiming to come from itself
    assert rejected and all(e.kind == "rejected_own_system_id" and e.agent == 1 for e in rejected)
    assert sv.describe()["spoofed_packets_accepted"] > 0


def test_with_signing_intruders_are_rejected_and_genuine_sender_survives():
    sv = _surveillance(_threat_settings(signing=True))
    for _, truth, tt in _fly(sv, 200):
        assert not tt.valid[:, N].any()
        off = ~np.eye(N, dtype=bool)
        assert tt.valid[:, :N][off].all()  # A2's own stream is never locked out by the forgeries
        assert np.all(
            np.abs(tt.position_m[:, 1] - truth.position_m[1])[[0, 2, 3]] <= BOUND_M + 3.0 * 0.1 * 6
        )
    d = sv.describe()
    assert d["spoofed_packets_accepted"] == 0
    intruder_packets = d["packets_sent_by_intruders"]
    # every intruder packet rejected at every receiver, for its signature
    assert d["spoofed_packets_rejected"] == intruder_packets * N
    assert sum(s.rejected for s in sv.statistics()) == intruder_packets * N
    assert {e.kind for e in sv.drain_events()} == {"rejected_bad_signature"}


def test_decode_once_fan_out_equals_decoding_per_receiver():
    s = replace(
        _threat_settings(signing=True),
        drop_prob=0.2,
        burst=BurstLoss(0.1, 0.3, 0.9),
        latency_s=0.05,
        jitter_s=0.2,  # reorders datagrams of one sender: exercises the replay rule
        position_noise_m=0.5,
        velocity_noise_mps=0.1,
        range_m=70.0,
    )
    shared, per_rx = _surveillance(s), _surveillance(s, decode_per_receiver=True)
    for (_, _, a), (_, _, b) in zip(_fly(shared, 300), _fly(per_rx, 300), strict=True):
        for name in ("age_s", "valid"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        # the shared path converts a whole broadcast to NED in one vectorised call:
        # identical up to floating-point rounding of the batched geodesy
        for name in ("position_m", "orientation_rad", "speed_mps"):
            np.testing.assert_allclose(
                getattr(a, name), getattr(b, name), rtol=0, atol=BATCH_ROUNDING
            )
    assert shared.statistics() == per_rx.statistics()
    assert shared.drain_events() == per_rx.drain_events()
    st = shared.statistics()
    assert sum(x.dropped for x in st) > 0 and sum(x.rejected for x in st) > 0


@pytest.mark.parametrize("message", ["ADSB_VEHICLE", "GLOBAL_POSITION_INT"])
def test_fleet_broadcast_arrays_equal_decoding_per_receiver(message):
    """Unsigned, unjittered broadcasts take the array path (one decode, one store update per
    broadcast instant); tracks, counts and events equal every receiver decoding its own
    copy, with losses, range limits, a departing aircraft and unsigned intruders."""
    s = replace(
        _threat_settings(signing=False),
        message=message,
        drop_prob=0.2,
        latency_s=0.03,
        position_noise_m=0.5,
        range_m=70.0,
    )
    shared, per_rx = _surveillance(s), _surveillance(s, decode_per_receiver=True)
    flights = zip(
        _fly(shared, 300, active_until={2: 150}),
        _fly(per_rx, 300, active_until={2: 150}),
        strict=True,
    )
    for (_, _, a), (_, _, b) in flights:
        for name in ("age_s", "valid"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        for name in ("position_m", "orientation_rad", "speed_mps"):
            np.testing.assert_allclose(
                getattr(a, name), getattr(b, name), rtol=0, atol=BATCH_ROUNDING
            )
    assert shared.statistics() == per_rx.statistics()
    assert shared.drain_events() == per_rx.drain_events()
    datagrams = shared.broadcaster.encode(9.0, range(N), START, np.ones((N, 3)), np.zeros((N, 3)))
    assert isinstance(shared.receiver.decode_fleet(datagrams), FleetBroadcast)


def test_packet_accounting_is_complete():
    s = replace(_threat_settings(signing=True), drop_prob=0.3)
    sv = _surveillance(s)
    for _ in _fly(sv, 150):
        pass
    st = sv.statistics()
    addressed = sum(x.sent for x in st) * (N - 1) + sv.describe()["packets_sent_by_intruders"] * N
    assert sum(x.delivered + x.dropped + x.rejected for x in st) == addressed
    assert sum(x.dropped for x in st) / (sum(x.sent for x in st) * (N - 1)) == pytest.approx(
        0.3, abs=0.06
    )


def test_same_seed_reproduces_run():
    s = replace(BASE, rate_hz=10.0, drop_prob=0.3, jitter_s=0.1, position_noise_m=1.0)
    runs = []
    for _ in range(2):
        sv = _surveillance(s)
        runs.append([tt.position_m.copy() for _, _, tt in _fly(sv, 100)])
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))


def test_tlog_is_read_by_mavlogdump(tmp_path: Path):
    sv = _surveillance(_threat_settings(signing=True))
    for _ in _fly(sv, 50):
        pass
    path = sv.write_tlog(tmp_path / "traffic.tlog")
    n_packets = sum(x.sent for x in sv.statistics()) + sv.describe()["packets_sent_by_intruders"]
    tool = Path(sys.executable).with_name("mavlogdump.py")
    env = {**os.environ, "MAVLINK20": "1", "TZ": "UTC"}
    out = subprocess.run(
        [sys.executable, str(tool), str(path)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        timeout=60,
    ).stdout.splitlines()
    # line format: "2024-01-01 00:00:00.00: ATTITUDE {...}"
    types = [line.split(": ", 1)[1].split(" ", 1)[0] for line in out if line]
    # plus one HEARTBEAT per aircraft at t = 0 (the run is shorter than a second)
    assert types.count("HEARTBEAT") == len(AGENT_IDS)
    assert len(types) == n_packets + len(AGENT_IDS)
    assert types.count("ADSB_VEHICLE") == types.count("ATTITUDE") == n_packets // 2
    assert out[0].startswith("2024-01-01 00:00:00.00") and out[-1].startswith(
        "2024-01-01 00:00:00.50"
    )


def test_from_scenario_rejects_bad_intruders():
    from atm_dnf.errors import InputError
    from atm_dnf.scenario.model import AgentSpec, PlannerParams, Scenario, SimulationSettings, World

    agents = tuple(
        AgentSpec(a, 1.0, tuple(START[k]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0))
        for k, a in enumerate(AGENT_IDS)
    )
    bad = replace(
        BASE,
        intruders=(
            IntruderSpec(kind="ghost", system_id=2),
            IntruderSpec(kind="false_position", target="Z9"),
        ),
    )
    sc = Scenario(
        "x", World(100.0), SimulationSettings(physics_hz=PHYSICS_HZ), PlannerParams(), bad, agents
    )
    with pytest.raises(InputError) as err:
        MavlinkSurveillance.from_scenario(sc)
    assert len(err.value.problems) == 2
    assert (
        "intruders[0].system_id" in err.value.problems[0]
        and "intruders[1].target" in err.value.problems[1]
    )
