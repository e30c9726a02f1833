"""The track rows of every planner tick equal a fresh build from the report store.

Between deliveries :meth:`Receiver.track_rows` reuses what the store derived
once per stored report (angles, speeds, velocities) and computes only what
depends on t (ages, expiry, dead reckoning) in one compiled pass
(:mod:`atm_dnf.surveillance.track_kernel`). These tests compare, bit for bit,
every table a closed-loop run's planner saw with
:meth:`ReportStore.build` at the same instant, the age statistics with the
numpy sums over those builds, and the expiry events with the expiries of the
builds; and the stale-track monitor's kernel and the observation's flat gathers
with the numpy expressions they replace.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.planners.observation import ObservationBuilder
from atm_dnf.run.monitor_kernel import stale_track_counts
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import BurstLoss, IntruderSpec, Scenario
from atm_dnf.state import FleetState, forward_unit_vector
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance
from atm_dnf.surveillance.tracks import TrackTable

STALE_SLACK_S = 1e-9  # [s] the stale-track monitor's float slack (simulation.note_tracks)


class _CheckedSurveillance(MavlinkSurveillance):
    """MAVLink surveillance that also builds every table afresh from its store."""

    def _init_state(self) -> None:
        super()._init_state()
        self.pairs: list[tuple[float, TrackTable, tuple[np.ndarray, ...]]] = []
        self.ref_age_sum = np.zeros(self.n_agents)
        self.ref_samples = np.zeros(self.n_agents, dtype=np.int64)
        self.ref_expired = 0
        self._ref_prev = np.zeros((self.n_agents, self.store.n_slots), dtype=bool)

    def tracks(self, t_s: float) -> TrackTable:
        table = super().tracks(t_s)  # delivers what is due, then the table of record
        s = self.settings
        built = self.store.build(t_s, dead_reckoning=s.dead_reckoning, max_age_s=s.max_age_s)
        _, orient, speed, age, valid = built
        velocity = speed[..., None] * forward_unit_vector(orient[..., 1], orient[..., 2])
        self.ref_age_sum += np.where(valid, age, 0.0).sum(axis=1)
        self.ref_samples += valid.sum(axis=1)
        expired = self._ref_prev & ~valid & self._listening[:, None] & self.store.has_position
        self.ref_expired += int(expired.sum())
        self._ref_prev = valid
        self.pairs.append((t_s, table, (*built, velocity)))
        return table


def _seed_fast(duration_s: float) -> Scenario:
    sc = load_scenario(scenarios_dir() / "seed_4agents.toml")
    sim = replace(sc.simulation, physics_hz=200, planner_hz=100, log_hz=50, duration_s=duration_s)
    return replace(sc, simulation=sim)


def _mavlink(sc: Scenario, **settings: object) -> Scenario:
    return replace(sc, surveillance=replace(sc.surveillance, kind="mavlink", **settings))


CASES = {
    # lossy and latent, tracks expiring between broadcasts
    "lossy_latent": dict(
        rate_hz=20.0, latency_s=0.05, drop_prob=0.3, position_noise_m=0.01, max_age_s=0.12
    ),
    # jittered, bursty, ghost and false-position intruders, no dead reckoning
    "jitter_intruders": dict(
        rate_hz=50.0,
        latency_s=0.02,
        jitter_s=0.015,
        burst=BurstLoss(0.1, 0.3, 0.9),
        max_age_s=0.1,
        dead_reckoning=False,
        intruders=(
            IntruderSpec("ghost", position_m=(0.1, 0.1, 0.0), velocity_mps=(0.1, 0.0, 0.0)),
            IntruderSpec("false_position", target="A2", offset_m=(0.05, 0.0, 0.0)),
        ),
    ),
    # signed, GLOBAL_POSITION_INT
    "signed_gpi": dict(
        rate_hz=20.0,
        message="GLOBAL_POSITION_INT",
        signing=True,
        key_passphrase="track rows",
        drop_prob=0.3,
        max_age_s=0.08,
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_planner_tick_table_equals_a_fresh_build(case: str) -> None:
    sc = _mavlink(_seed_fast(2.0), **CASES[case])
    sv = _CheckedSurveillance.from_scenario(sc)
    result = Simulation(sc, surveillance=sv).run()
    assert result.status == "ok"
    assert len(sv.pairs) == 201  # every planner tick of 2 s at 100 Hz
    n_valid = 0
    for _, table, (pos, orient, speed, age, valid, velocity) in sv.pairs:
        assert np.array_equal(table.position_m, pos)
        assert np.array_equal(table.orientation_rad, orient)
        assert np.array_equal(table.speed_mps, speed)
        assert np.array_equal(table.age_s, age)
        assert np.array_equal(table.valid, valid)
        assert table.velocity_mps is not None
        assert np.array_equal(table.velocity_mps, velocity)
        assert np.array_equal(table.track_velocity_mps(), velocity)
        n_valid += int(valid.sum())
    assert 0 < n_valid < 201 * 4 * 3  # some tracks valid, some missing or expired
    rx = sv.receiver
    assert np.array_equal(rx.track_age_sum_s, sv.ref_age_sum)  # the same sums, bit for bit
    assert np.array_equal(rx.track_age_samples, sv.ref_samples)
    expiries = [e for e in result.events if e.kind == "track_expired"]
    assert sv.ref_expired > 0
    assert len(expiries) == sv.ref_expired


def _random_tables(seed: int) -> list[tuple[TrackTable, np.ndarray, FleetState]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(200):
        n = int(rng.integers(1, 20))
        m = n + int(rng.integers(0, 3))
        valid = rng.random((n, m)) < 0.8
        table = TrackTable(
            rng.normal(0, 100, (n, m, 3)),
            rng.normal(0, 2, (n, m, 3)),
            rng.normal(0, 50, (n, m)),
            rng.uniform(1, 5, (n, m)),
            np.where(rng.random((n, m)) < 0.1, np.inf, rng.uniform(0, 1, (n, m))),
            valid,
        )
        own = FleetState(
            rng.normal(0, 100, (n, 3)),
            rng.normal(0, 1, (n, 3)),
            rng.uniform(1, 50, n),
            rng.random(n) < 0.85,
        )
        out.append((table, rng.uniform(0.01, 0.9, 1), own))
    return out


def test_stale_track_kernel_equals_numpy() -> None:
    for table, period, own in _random_tables(1):
        n, active = own.n_agents, own.active
        old = ~table.valid[:, :n] | (table.age_s[:, :n] > float(period[0]) + STALE_SLACK_S)
        np.fill_diagonal(old, False)
        expected = active & np.any(old & active[None, :], axis=1)
        got = np.zeros(n, dtype=np.int64)
        stale_track_counts(table.age_s, table.valid, active, float(period[0]) + STALE_SLACK_S, got)
        assert np.array_equal(got, expected.astype(np.int64))


def test_observation_gathers_equal_per_entry_velocities() -> None:
    """from_tracks' flat gathers (and the table's velocities, given or computed) equal the
    per-entry expression speed[i, j] * J(orientation[i, j]), bit for bit."""
    for table, _, own in _random_tables(2):
        n = own.n_agents
        listed = table.valid & own.active[:, None]
        listed[np.arange(n), np.arange(n)] = False
        rows, cols = np.nonzero(listed)
        o = table.orientation_rad[rows, cols]
        velocity = table.speed_mps[rows, cols][:, None] * forward_unit_vector(o[:, 1], o[:, 2])
        given = replace(table, velocity_mps=table.track_velocity_mps())
        builder = ObservationBuilder(np.ones(n), np.zeros((n, 3)), np.zeros((n, 2)))
        for t in (table, given):
            obs = builder.from_tracks(own, t)
            assert np.array_equal(obs.nbr_track, cols)
            assert np.array_equal(obs.nbr_position_m, table.position_m[rows, cols])
            assert np.array_equal(obs.nbr_velocity_mps, velocity)
            assert np.array_equal(obs.nbr_radius_m, table.radius_m[rows, cols])
