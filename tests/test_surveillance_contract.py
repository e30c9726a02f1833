"""The Surveillance contract, checked on every implementation with the same flight.

Implementations: ``ideal`` (:class:`IdealSurveillance`), MAVLink in memory
(:class:`MavlinkSurveillance`: loss, jitter, signing, a ghost intruder), the
UDP transport's radios (:class:`WorkerLink`, one per aircraft, real sockets on
loopback, clocked here as the coordinator clocks them) and the replay of a
recorded tlog (:class:`TlogReplay`). Each flies the same four aircraft
(straight and level at 20 m/s, one of them leaving at t = 2 s) for 4 s and
must keep the same invariants: shapes, a diagonal that is never valid,
valid tracks that are finite, close to the truth, no older than ``max_age_s``
and never going back in time, tracks of a departed aircraft that expire,
consistent message counters, a JSON-ready description and a tlog whose
stamps never go back.
"""

from __future__ import annotations

import json
import math
import socket
from collections.abc import Iterator
from dataclasses import dataclass, replace
from multiprocessing import Pipe
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import IntruderSpec, SurveillanceSettings
from atm_dnf.state import FleetState
from atm_dnf.surveillance.heartbeat import heartbeat_due
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance
from atm_dnf.surveillance.replay import TlogReplay
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S
from atm_dnf.surveillance.tracks import (
    IdealSurveillance,
    LinkStatistics,
    Surveillance,
    SurveillanceEvent,
    TrackTable,
)
from atm_dnf.surveillance.traffic_log import split_tlog
from atm_dnf.transport.link import WorkerLink

FRAME = LocalFrame(37.62, -122.38, 500.0)
N = 4
IDS = [f"A{k + 1}" for k in range(N)]
RADIUS_M = np.full(N, 25.0)
PHYSICS_HZ = 50
PLANNER_EVERY = 5  # ticks: 10 Hz planner
DURATION_S = 4.0
N_TICKS = round(DURATION_S * PHYSICS_HZ)
LEAVES = 2  # aircraft index that stops flying ...
LEAVES_AT_TICK = 100  # ... at t = 2 s
SPEED_MPS = 20.0
START_M = np.array(
    [[0.0, 0.0, -100.0], [400.0, 0.0, -120.0], [0.0, 400.0, -90.0], [-300.0, -300.0, -110.0]]
)
AZIMUTH_RAD = np.array([0.0, math.pi / 2, -math.pi / 2, math.pi / 4])
GHOST_ID = 200
SETTINGS = SurveillanceSettings(
    kind="mavlink",
    rate_hz=10.0,
    latency_s=0.04,
    jitter_s=0.02,
    drop_prob=0.1,
    max_age_s=1.0,
    signing=True,
    key_passphrase="contract key",
    intruders=(IntruderSpec(kind="ghost", system_id=GHOST_ID, position_m=(0.0, 200.0, -100.0)),),
)
# [m] a valid track of an aircraft in straight flight, dead-reckoned: quantisation (< 1 cm),
# velocity quantisation * age (< 1 cm/s * 1 s) and course quantisation (5e-5 rad * 20 m/s * 1 s)
TRACK_ERROR_M = 0.05
TIME_EPS_S = 1e-9  # [s] float slack on reconstructed measurement times
BATCH_ROUNDING = 1e-9  # [m, rad, m/s] batched against one-by-one geodesy of the same bytes
SEED = 11


def truth_at(tick: int) -> FleetState:
    """Four aircraft in straight and level flight; ``LEAVES`` is inactive from its tick on."""
    t = tick / PHYSICS_HZ
    heading = np.stack([np.cos(AZIMUTH_RAD), np.sin(AZIMUTH_RAD), np.zeros(N)], axis=1)
    active = np.ones(N, dtype=bool)
    active[LEAVES] = tick < LEAVES_AT_TICK
    t_flown = np.where(active, t, LEAVES_AT_TICK / PHYSICS_HZ)
    return FleetState(
        position_m=START_M + SPEED_MPS * t_flown[:, None] * heading,
        orientation_rad=np.stack([np.zeros(N), np.zeros(N), AZIMUTH_RAD], axis=1),
        speed_mps=np.full(N, SPEED_MPS),
        active=active,
    )


# --- the UDP transport's radios in one process ---------------------------------------


class LoopbackFleet(Surveillance):
    """N :class:`WorkerLink` radios on real loopback sockets, clocked like the coordinator.

    At a planner tick every radio has broadcast (in :meth:`update`); each is
    told how many datagrams every other one has sent it before it reads its
    socket, exactly the ``("go", counts)`` of :mod:`atm_dnf.transport.coordinator`.
    Column order is the fleet's (a radio's own row puts itself first).
    """

    def __init__(self, settings: SurveillanceSettings) -> None:
        self.socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(N)]
        for s in self.socks:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            s.bind(("127.0.0.1", 0))
        peers = [s.getsockname() for s in self.socks]
        pipes = [Pipe(duplex=True) for _ in range(N)]
        self.control: list[Connection] = [p[0] for p in pipes]
        self.links = [
            WorkerLink(
                settings,
                index=i,
                agent_ids=IDS,
                radius_m=RADIUS_M,
                frame=FRAME,
                physics_hz=PHYSICS_HZ,
                seed=SEED,
                sock=self.socks[i],
                peers=peers,
                conn=pipes[i][1],
                control_timeout_s=10.0,
                recv_timeout_s=5.0,
            )
            for i in range(N)
        ]

    @staticmethod
    def _own(truth: FleetState, i: int) -> FleetState:
        s = slice(i, i + 1)
        return FleetState(
            truth.position_m[s], truth.orientation_rad[s], truth.speed_mps[s], truth.active[s]
        )

    def reset(self, truth: FleetState, t_s: float) -> None:
        for i, link in enumerate(self.links):
            link.reset(self._own(truth, i), t_s)

    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        for i, link in enumerate(self.links):
            link.update(tick, t_s, self._own(truth, i))

    def tracks(self, t_s: float) -> TrackTable:
        rows = []
        for i, link in enumerate(self.links):
            counts = [int(self.links[j].sent_to[i]) for j in range(N)]
            self.control[i].send(("go", counts))
            row = link.tracks(t_s)
            at = self.control[i].recv()
            assert at[0] == "at" and at[1] == round(t_s * PHYSICS_HZ)
            order = np.argsort(link._columns)  # back to fleet order
            rows.append([a[0][order] for a in _arrays(row)])
        stacked = [np.stack([r[k] for r in rows]) for k in range(6)]
        return TrackTable(*stacked)

    def statistics(self) -> list[LinkStatistics]:
        stats = [link.statistics()[0] for link in self.links]
        for link in self.links:  # losses are counted by the sender
            for i, k in enumerate(link.dropped_to):
                stats[i].dropped += int(k)
        return stats

    def drain_events(self) -> list[SurveillanceEvent]:
        out = []
        for i, link in enumerate(self.links):
            out += [replace(e, agent=i) for e in link.drain_events()]
        return out

    def tlog_bytes(self) -> bytes:
        packets = []
        for i, link in enumerate(self.links):
            packets += [
                (stamp, i, k, p) for k, (stamp, p) in enumerate(split_tlog(link.tlog_bytes()))
            ]
        packets.sort()
        return b"".join(stamp.to_bytes(8, "big") + p for stamp, _, _, p in packets)

    def describe(self) -> dict[str, Any]:
        return {"kind": "mavlink", "transport": "udp", "radios": [x.describe() for x in self.links]}

    def close(self) -> None:
        for link in self.links:
            link.close()


def _arrays(table: TrackTable) -> list[np.ndarray]:
    return [
        table.position_m,
        table.orientation_rad,
        table.speed_mps,
        table.radius_m,
        table.age_s,
        table.valid,
    ]


# --- the implementations ---------------------------------------------------------------


def _memory(settings: SurveillanceSettings = SETTINGS) -> MavlinkSurveillance:
    return MavlinkSurveillance(
        settings, agent_ids=IDS, radius_m=RADIUS_M, frame=FRAME, physics_hz=PHYSICS_HZ, seed=SEED
    )


def _recorded_tlog(settings: SurveillanceSettings = SETTINGS) -> bytes:
    sv = _memory(settings)
    for _ in fly(sv):
        pass
    return sv.tlog_bytes()


def _replay(settings: SurveillanceSettings = SETTINGS) -> TlogReplay:
    return TlogReplay(
        _recorded_tlog(settings), settings, agent_ids=IDS, radius_m=RADIUS_M, frame=FRAME
    )


BUILDERS = {
    "ideal": lambda: IdealSurveillance(RADIUS_M),
    "mavlink_memory": _memory,
    "mavlink_udp_loopback": lambda: LoopbackFleet(replace(SETTINGS, intruders=())),
    "tlog_replay": _replay,
}
TRANSMITS = {"mavlink_memory", "mavlink_udp_loopback"}  # their tlog is what they sent


@dataclass(frozen=True)
class Sample:
    tick: int
    t_s: float
    truth: FleetState
    table: TrackTable
    events: list[SurveillanceEvent]


def fly(sv: Surveillance) -> Iterator[Sample]:
    """The contract flight: update every tick, tracks at every planner tick."""
    sv.reset(truth_at(0), 0.0)
    for tick in range(N_TICKS + 1):
        t = tick / PHYSICS_HZ
        truth = truth_at(tick)
        sv.update(tick, t, truth)
        if tick % PLANNER_EVERY == 0:
            yield Sample(tick, t, truth, sv.tracks(t), sv.drain_events())


@dataclass
class Flight:
    name: str
    samples: list[Sample]
    stats: list[LinkStatistics]
    description: dict[str, Any]
    tlog: bytes
    events: list[SurveillanceEvent]


@pytest.fixture(scope="module", params=sorted(BUILDERS))
def flight(request: pytest.FixtureRequest) -> Flight:
    sv = BUILDERS[request.param]()
    try:
        samples = list(fly(sv))
        events = [e for s in samples for e in s.events] + sv.drain_events()
        return Flight(
            request.param, samples, sv.statistics(), sv.describe(), sv.tlog_bytes(), events
        )
    finally:
        sv.close()


# --- the contract ----------------------------------------------------------------------


def test_shapes_fleet_columns_first_and_diagonal_never_valid(flight: Flight):
    for s in flight.samples:
        tt = s.table
        assert tt.n_agents == N and tt.n_tracks >= N
        m = tt.n_tracks
        assert tt.position_m.shape == tt.orientation_rad.shape == (N, m, 3)
        assert tt.speed_mps.shape == tt.radius_m.shape == tt.age_s.shape == tt.valid.shape
        assert tt.valid.shape == (N, m) and tt.valid.dtype == bool
        assert not tt.valid[np.arange(N), np.arange(N)].any()
        assert np.array_equal(tt.radius_m[:, :N], np.broadcast_to(RADIUS_M, (N, N)))


def test_valid_tracks_are_finite_recent_and_close_to_the_truth(flight: Flight):
    n_valid = 0
    for s in flight.samples:
        tt = s.table
        v = tt.valid
        n_valid += int(v.sum())
        assert np.isfinite(tt.position_m[v]).all() and np.isfinite(tt.orientation_rad[v]).all()
        assert np.isfinite(tt.speed_mps[v]).all() and (tt.radius_m[v] > 0).all()
        assert (tt.age_s[v] >= 0.0).all() and (tt.age_s[v] <= SETTINGS.max_age_s + TIME_EPS_S).all()
        fleet = v[:, :N] & s.truth.active[None, :]  # tracks of an aircraft still flying
        err = np.linalg.norm(tt.position_m[:, :N] - s.truth.position_m[None, :, :], axis=2)
        assert (err[fleet] <= TRACK_ERROR_M).all(), float(err[fleet].max())
        speed_err = np.abs(tt.speed_mps[:, :N] - s.truth.speed_mps[None, :])
        assert (speed_err[fleet] <= TRACK_ERROR_M).all()
        track = tt.track(0, 1)
        assert track.valid == bool(v[0, 1]) and track.age_s == float(tt.age_s[0, 1])
    assert n_valid > 0.5 * len(flight.samples) * N * (N - 1)  # most tracks are usable


def test_measurement_times_never_go_back(flight: Flight):
    """t - age (when the newest information was measured) never decreases while valid."""
    prev_t_meas = None
    prev_valid = None
    for s in flight.samples:
        t_meas = s.t_s - s.table.age_s
        if prev_t_meas is not None:
            both = prev_valid & s.table.valid
            assert (t_meas[both] >= prev_t_meas[both] - TIME_EPS_S).all()
        prev_t_meas, prev_valid = t_meas, s.table.valid
    ts = [s.t_s for s in flight.samples]
    assert ts == sorted(ts)


def test_tracks_of_a_departed_aircraft_expire(flight: Flight):
    """Nobody holds a valid track of ``LEAVES`` from ``max_age_s`` after it left."""
    t_left = LEAVES_AT_TICK / PHYSICS_HZ
    late = [s for s in flight.samples if s.t_s > t_left + SETTINGS.max_age_s + TIME_EPS_S]
    assert late
    for s in late:
        assert not s.table.valid[:, LEAVES].any()
        assert not s.table.valid[LEAVES, :].any()  # and it holds no valid tracks itself


def test_counters_are_consistent(flight: Flight):
    st = flight.stats
    if flight.name == "ideal":
        assert st == []
        return
    assert len(st) == N
    for x in st:
        assert min(x.sent, x.delivered, x.dropped, x.rejected, x.track_age_samples) >= 0
        assert x.track_age_sum_s >= 0.0
        assert x.track_age_samples == 0 or 0.0 <= x.mean_track_age_s <= SETTINGS.max_age_s
    intruder = int(flight.description.get("packets_sent_by_intruders", 0))
    for i in range(N):  # what reached i cannot exceed what the others (and intruders) sent
        others = sum(st[j].sent for j in range(N) if j != i)
        assert st[i].delivered + st[i].dropped + st[i].rejected <= others + intruder
    total_sent = sum(x.sent for x in st)
    assert total_sent >= sum(x.delivered for x in st) / (N - 1)
    samples = sum(int(s.table.valid[:, :N].sum()) for s in flight.samples)
    foreign = sum(int(s.table.valid[:, N:].sum()) for s in flight.samples)
    assert sum(x.track_age_samples for x in st) == samples + foreign
    if SETTINGS.drop_prob > 0 and flight.name in TRANSMITS:
        assert sum(x.dropped for x in st) > 0
    if flight.name in ("mavlink_memory", "tlog_replay"):  # the ghost's forged signatures
        assert sum(x.rejected for x in st) > 0
        assert any(e.kind == "rejected_bad_signature" for e in flight.events)


def test_events_are_in_the_run_and_name_an_aircraft(flight: Flight):
    for e in flight.events:
        assert 0.0 <= e.t_s <= DURATION_S + TIME_EPS_S
        assert -1 <= e.agent < N and e.kind


def test_description_is_json_ready(flight: Flight):
    d = flight.description
    assert isinstance(d.get("kind"), str)
    assert json.loads(json.dumps(d)) == d


def test_tlog_stamps_never_go_back_and_packets_parse(flight: Flight):
    if flight.name == "ideal":
        assert flight.tlog == b""
        return
    packets = split_tlog(flight.tlog)
    stamps = [stamp for stamp, _ in packets]
    assert stamps == sorted(stamps)
    t0_us = round(DEFAULT_EPOCH_UNIX_S * 1e6)
    assert t0_us <= stamps[0] and stamps[-1] <= t0_us + round(DURATION_S * 1e6)
    mav = common.MAVLink(None)
    kinds = [mav.decode(bytearray(p)).get_type() for _, p in packets]
    beats = kinds.count("HEARTBEAT")
    # one HEARTBEAT per aircraft flying at every whole second
    expected_beats = sum(
        int(truth_at(tick).active.sum())
        for tick in range(N_TICKS + 1)
        if heartbeat_due(tick, PHYSICS_HZ)
    )
    assert beats == expected_beats
    if flight.name in TRANSMITS:
        intruder = int(flight.description.get("packets_sent_by_intruders", 0))
        assert len(packets) - beats == sum(x.sent for x in flight.stats) + intruder


# --- replay against the live run ------------------------------------------------------


def test_replay_of_a_lossless_run_rebuilds_its_tracks():
    """No loss, no delay: every receiver got every packet at its send time, which is
    what a replay delivers, so validity and ages are the same and the tracks agree to
    the rounding of batched against one-by-one geodesy."""
    lossless = replace(SETTINGS, latency_s=0.0, jitter_s=0.0, drop_prob=0.0)
    live = list(fly(_memory(lossless)))
    replayed = list(fly(_replay(lossless)))
    assert len(live) == len(replayed)
    for a, b in zip(live, replayed, strict=True):
        assert np.array_equal(a.table.valid, b.table.valid)
        v = a.table.valid
        assert np.array_equal(a.table.age_s[v], b.table.age_s[v])
        for x, y in zip(_arrays(a.table)[:3], _arrays(b.table)[:3], strict=True):
            assert np.abs(x[v] - y[v]).max(initial=0.0) <= BATCH_ROUNDING
