"""Closed-loop runs with MAVLink surveillance (in-memory transport): planner + kinematic model.

Fast variants of the shipped scenarios run physics at 200 Hz and the planner at
100 Hz (the seed scenario still converges with no loss of clearance there); the
shipped rates (1000 Hz / 1000 Hz) are covered by the slow test.

Trajectory bound with MAVLink at the planner's rate and no loss: the
decoded positions are within the quantisation bound ``q`` (0.55 cm north,
0.44 cm east, 0.05 cm down, |q| = 0.71 cm at the default origin) of the
truth, velocities within 0.5 cm/s per component. The paper's law is very
sensitive during the conflict (the ideal run with ONE start coordinate moved
by 1 mm deviates by 1.29 m at t = 1.4 s), so the mid-run difference is not a
small multiple of q; what is bounded by q is the outcome: same collision-free
resolution (no pair below its clearance), same arrivals, and final positions
within 2|q| of each other (measured at the shipped rates: final 3 mm, mid-run
up to 1.4 m; even which pair comes closest, and how close, can change with a
perturbation of this size: 0.635 m against 0.657 m at 200 Hz / 100 Hz).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.execute import execute_run
from atm_dnf.run.folder import summarise_pairs, summary_frame
from atm_dnf.run.reader import read_run_folder
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import IntruderSpec, Scenario
from atm_dnf.surveillance.codec import position_quantisation_bound_m
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

Q_M = float(np.linalg.norm(position_quantisation_bound_m(37.62)))  # [m] 0.0071


def _load(name: str) -> Scenario:
    return load_scenario(scenarios_dir() / f"{name}.toml")


def _fast(sc: Scenario, duration_s: float | None = None) -> Scenario:
    sim = replace(sc.simulation, physics_hz=200, planner_hz=100, log_hz=50)
    if duration_s is not None:
        sim = replace(sim, duration_s=duration_s)
    return replace(sc, simulation=sim)


def _mavlink(sc: Scenario, **settings) -> Scenario:
    s = replace(sc.surveillance, kind="mavlink", rate_hz=float(sc.simulation.planner_hz))
    return replace(sc, surveillance=replace(s, **settings))


def _assert_same_outcome(ideal: RunResult, mav: RunResult) -> None:
    assert ideal.status == mav.status == "ok"
    for r in (ideal, mav):
        pairs = summarise_pairs(r.scenario, r.t_s, r.position_m, r.active)
        assert not pairs["violated"].any()
    a, b = summary_frame(ideal), summary_frame(mav)
    assert a["arrived"].all() and b["arrived"].all()
    final = np.linalg.norm(ideal.position_m[-1] - mav.position_m[-1], axis=1)
    assert final.max() <= 2 * Q_M
    stats = mav.link_stats
    assert all(s.dropped == 0 and s.rejected == 0 and s.mean_track_age_s == 0.0 for s in stats)


def test_seed_mavlink_at_planner_rate_same_outcome_as_ideal():
    sc = _fast(_load("seed_4agents"))
    _assert_same_outcome(Simulation(sc).run(), Simulation(_mavlink(sc)).run())


@pytest.mark.slow
def test_seed_mavlink_at_shipped_rates_same_outcome_as_ideal():
    """The shipped seed scenario as is (1 kHz physics, planner and broadcast): ~2 min."""
    sc = _load("seed_4agents")
    _assert_same_outcome(Simulation(sc).run(), Simulation(_mavlink(sc)).run())


def test_loss_and_latency_degrade_but_run_completes(tmp_path: Path):
    sc = _fast(_load("ring_6agents"), duration_s=20.0)
    lossy = _mavlink(sc, rate_hz=10.0, drop_prob=0.2, latency_s=0.5)
    out = execute_run(lossy, tmp_path / "lossy", plots=False)
    ideal = execute_run(sc, tmp_path / "ideal", plots=False)
    assert out.exit_code == 0 and ideal.exit_code == 0
    run = read_run_folder(out.out_dir)
    s = run.summary
    for col in ("msgs_sent", "msgs_delivered", "msgs_dropped", "msgs_rejected", "mean_track_age_s"):
        assert col in s.columns
    addressed = s["msgs_delivered"] + s["msgs_dropped"]
    n = int(addressed.sum())
    ratio = s["msgs_delivered"].sum() / n
    assert abs(ratio - 0.8) <= 5 * np.sqrt(0.2 * 0.8 / (n / 2))  # datagrams of 2 packets
    assert (s["msgs_rejected"] == 0).all()
    # age at a planner tick = latency + time since the newest delivered broadcast
    assert (s["mean_track_age_s"] >= 0.5).all() and (s["mean_track_age_s"] <= 0.5 + 0.2).all()
    ideal_sep = read_run_folder(ideal.out_dir).summary["min_separation_m"]
    assert not np.allclose(s["min_separation_m"], ideal_sep)  # the run is visibly different
    tlog = (out.out_dir / "traffic.tlog").stat().st_size
    assert tlog > 8 * s["msgs_sent"].sum()  # 8-byte stamp + packet, every packet sent


def _blocked(sc: Scenario, mask: np.ndarray) -> RunResult:
    sv = MavlinkSurveillance.from_scenario(sc, link_mask=mask)
    return Simulation(sc, surveillance=sv).run()


def _move_start(sc: Scenario, k: int, delta_m: tuple[float, float, float]) -> Scenario:
    agents = list(sc.agents)
    p = agents[k].position_m
    agents[k] = replace(
        agents[k], position_m=tuple(float(a + d) for a, d in zip(p, delta_m, strict=True))
    )
    return replace(sc, agents=tuple(agents))


def test_dropping_every_message_from_j_to_i_makes_i_independent_of_j():
    sc = _mavlink(_fast(_load("headon_2agents"), duration_s=6.0))
    blocked = np.ones((2, 2), dtype=bool)
    blocked[1, 0] = False  # nothing from A2 (j = 1) reaches A1 (i = 0)
    moved = _move_start(sc, 1, (0.0, 0.1, 0.05))
    a, b = _blocked(sc, blocked), _blocked(moved, blocked)
    assert np.array_equal(a.position_m[:, 0], b.position_m[:, 0])  # bit-identical
    assert np.array_equal(a.u_mps[:, 0], b.u_mps[:, 0])
    assert not np.array_equal(a.position_m[:, 1], b.position_m[:, 1])
    # with the link open, A1 does react to A2's start (so the check above has teeth)
    open_ = np.ones((2, 2), dtype=bool)
    assert not np.array_equal(
        _blocked(sc, open_).position_m[:, 0], _blocked(moved, open_).position_m[:, 0]
    )


def test_ghost_intruder_changes_outcome_without_signing_and_is_ignored_with_it():
    sc = _mavlink(_fast(_load("seed_4agents"), duration_s=8.0), key_passphrase="seed fleet key")
    ghost = (IntruderSpec(kind="ghost", system_id=200, position_m=(0.0, 0.0, 0.0), rate_hz=10.0),)
    base = Simulation(replace(sc, surveillance=replace(sc.surveillance, signing=True))).run()
    signed = Simulation(
        replace(sc, surveillance=replace(sc.surveillance, signing=True, intruders=ghost))
    ).run()
    unsigned = Simulation(
        replace(sc, surveillance=replace(sc.surveillance, signing=False, intruders=ghost))
    ).run()
    assert np.array_equal(signed.position_m, base.position_m)  # every forged packet rejected
    assert sum(s.rejected for s in signed.link_stats) > 0
    assert any(e.kind == "rejected_bad_signature" for e in signed.events)
    # unsigned: the fleet avoids a phantom at the centre, and the outcome changes
    deviation = np.linalg.norm(unsigned.position_m - base.position_m, axis=2).max()
    assert deviation > 10 * 0.1  # ten clearances
    near_ghost = np.linalg.norm(unsigned.position_m, axis=2).min()
    assert near_ghost > np.linalg.norm(base.position_m, axis=2).min() + 0.1
    assert any(e.kind == "spoof_accepted" for e in unsigned.events)


def test_mavlink_with_jsbsim_flies_like_ideal():
    """Both flight models: four c172p (JSBSim) with ADS-B at 2 Hz against ideal, 20 s."""
    sc = _load("seed_4agents_c172p")
    sc = replace(sc, simulation=replace(sc.simulation, duration_s=20.0))
    ideal = Simulation(sc).run()
    mav = Simulation(_mavlink(sc, rate_hz=2.0)).run()
    assert ideal.status == mav.status == "ok"
    # tracks are 0..0.4 s old at the 10 Hz planner ticks (2 Hz broadcast): mean 0.2 s
    assert all(abs(s.mean_track_age_s - 0.2) < 0.01 for s in mav.link_stats)
    # dead-reckoned tracks at 50 m/s: the fleets fly within a metre of each other
    assert np.linalg.norm(ideal.position_m - mav.position_m, axis=2).max() < 1.0
