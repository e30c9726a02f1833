"""Airspace metrics on hand-built run-folder tables with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.metrics import (
    MINIMA,
    SeparationMinimum,
    agent_metrics,
    link_metrics,
    model_deviation,
    pair_metrics,
    physical_scale_reason,
    run_metrics,
    trajectories_from_states,
)

EXACT = 1e-9  # [m] closed-form closest approach of straight trajectories
DT = 0.05  # [s] log period of the hand-built runs


def _states(t: np.ndarray, positions: dict[str, np.ndarray], **extra: dict) -> pd.DataFrame:
    """A time-major states table: positions[agent] has shape (T, 3)."""
    rows = []
    for k, tk in enumerate(t):
        for ident, pos in positions.items():
            row = {"t_s": tk, "agent": ident, "x_m": pos[k, 0], "y_m": pos[k, 1], "z_m": pos[k, 2]}
            row.update({"u_mps": 1.0, "omega_bank_radps": 0.0, "omega_elevation_radps": 0.0})
            row.update({"omega_azimuth_radps": 0.0, "active": True, "saturated": False})
            for col, values in extra.items():
                if ident in values:
                    row[col] = values[ident][k]
            rows.append(row)
    return pd.DataFrame(rows)


def _crossing(dz: float) -> pd.DataFrame:
    """A flies +x from (-10, 0, 0), B flies +y from (2, -10, dz), both at 1 m/s.

    Relative position (12 - t, t - 10, dz): horizontal closest approach sqrt(2) at
    t = 11 s, which is not a log sample (t = 0.3 + k * DT).
    """
    t = 0.3 + DT * np.arange(500)
    a = np.stack([-10.0 + t, 0 * t, 0 * t], axis=1)
    b = np.stack([2.0 + 0 * t, -10.0 + t, dz + 0 * t], axis=1)
    return _states(t, {"A": a, "B": b})


def test_crossing_closest_approach_is_exact() -> None:
    trajectories = trajectories_from_states(_crossing(0.3))
    row = pair_metrics(trajectories, {"A": 1.0, "B": 1.0}).iloc[0]
    assert row["min_horizontal_m"] == pytest.approx(math.sqrt(2.0), abs=EXACT)
    assert row["closest_approach_m"] == pytest.approx(math.sqrt(2.0 + 0.09), abs=EXACT)
    assert row["time_of_closest_approach_s"] == pytest.approx(11.0, abs=1e-9)
    assert row["min_vertical_m"] == pytest.approx(0.3, abs=EXACT)
    assert row["clearance_m"] == 2.0


def test_clearance_loss_count_duration_severity() -> None:
    # dz = 0: |r|^2 = 2 + 2 u^2 (u = t - 11) < 4 for |u| < 1: one event of 2 s,
    # deepest intrusion 1 - sqrt(2) / 2 at u = 0
    row = pair_metrics(trajectories_from_states(_crossing(0.0)), {"A": 1.0, "B": 1.0}).iloc[0]
    assert row["los_dnf_count"] == 1
    assert row["los_dnf_duration_s"] == pytest.approx(2.0, abs=DT)
    sampled_best = 1.0 - math.sqrt(2.0 + 2.0 * (DT / 2) ** 2) / 2.0  # nearest sample is DT/2 away
    assert sampled_best - 1e-12 <= row["los_dnf_severity"] <= 1.0 - math.sqrt(2.0) / 2.0 + 1e-12


def test_cylinder_loss_needs_both_horizontal_and_vertical() -> None:
    cyl = SeparationMinimum("test", horizontal_m=1.8, vertical_m=0.5)
    # dz = 0.3 < 0.5: horizontal < 1.8 for 2 + 2u^2 < 3.24, i.e. |u| < sqrt(0.62)
    row = pair_metrics(trajectories_from_states(_crossing(0.3)), {"A": 0.1, "B": 0.1}, [cyl]).iloc[
        0
    ]
    assert row["los_test_count"] == 1
    assert row["los_test_duration_s"] == pytest.approx(2.0 * math.sqrt(0.62), abs=DT)
    # severity: min(1 - h/H, 1 - v/V) at the closest point = 1 - sqrt(2)/1.8 (< 1 - 0.3/0.5)
    assert row["los_test_severity"] == pytest.approx(1.0 - math.sqrt(2.0) / 1.8, abs=1e-3)
    # dz = 0.6 >= 0.5: never a loss
    row = pair_metrics(trajectories_from_states(_crossing(0.6)), {"A": 0.1, "B": 0.1}, [cyl]).iloc[
        0
    ]
    assert row["los_test_count"] == 0
    assert row["los_test_duration_s"] == 0.0
    assert row["los_test_severity"] == 0.0


def test_standard_minima_values() -> None:
    assert MINIMA["icao"].horizontal_m == pytest.approx(9260.0)
    assert MINIMA["icao"].vertical_m == pytest.approx(304.8)
    assert MINIMA["do365"].horizontal_m == pytest.approx(1219.2)
    assert MINIMA["do365"].vertical_m == pytest.approx(137.16)
    assert MINIMA["nmac"].horizontal_m == pytest.approx(152.4)
    assert MINIMA["nmac"].vertical_m == pytest.approx(30.48)


def test_two_separate_events_are_counted_twice() -> None:
    # B oscillates towards A: distance 3 - 2 cos(2 pi t / 10) dips below 2 twice in 20 s
    t = DT * np.arange(401)
    a = np.zeros((len(t), 3))
    b = np.stack([3.0 - 2.0 * np.cos(2 * np.pi * t / 10.0), 0 * t, 0 * t], axis=1)
    row = pair_metrics(trajectories_from_states(_states(t, {"A": a, "B": b})), {"A": 1.0, "B": 1.0})
    assert row.iloc[0]["los_dnf_count"] == 3  # t = 0 (distance 1), t = 10, t = 20
    assert row.iloc[0]["closest_approach_m"] == pytest.approx(1.0, abs=EXACT)


def test_inactive_aircraft_are_not_in_conflict() -> None:
    t = DT * np.arange(201)
    a = np.zeros((len(t), 3))
    b = np.stack([5.0 - 0.5 * t, 0 * t, 0 * t], axis=1)  # reaches A at t = 10
    active = {"B": t < 5.0}  # B left the encounter at t = 5 (distance 2.5)
    df = _states(t, {"A": a, "B": b}, active=active)
    row = pair_metrics(trajectories_from_states(df), {"A": 1.0, "B": 1.0}).iloc[0]
    assert row["los_dnf_count"] == 0
    assert row["closest_approach_m"] == pytest.approx(5.0 - 0.5 * (5.0 - DT), abs=EXACT)


def test_path_stretch_effort_and_saturation() -> None:
    # an L-shaped path (3 m north, then 4 m east) to a goal 5 m away: stretch 7 / 5
    t = 0.1 * np.arange(71)
    leg1 = np.stack([np.minimum(t, 3.0), 0 * t, 0 * t], axis=1)
    pos = leg1 + np.stack([0 * t, np.clip(t - 3.0, 0.0, 4.0), 0 * t], axis=1)
    omega = {"A": np.full(len(t), 0.1)}
    sat = {"A": t < 2.0}
    u = {"A": np.where(t < 3.0, 1.0, 2.0)}
    df = _states(t, {"A": pos}, omega_azimuth_radps=omega, saturated=sat, u_mps=u)
    summary = pd.DataFrame({"agent": ["A"], "arrived": [True], "arrival_time_s": [7.0]})
    row = agent_metrics(trajectories_from_states(df), {"A": [3.0, 4.0, 0.0]}, summary).iloc[0]
    assert row["path_length_m"] == pytest.approx(7.0, abs=1e-9)
    assert row["straight_line_m"] == pytest.approx(5.0, abs=1e-12)
    assert row["path_stretch"] == pytest.approx(1.4, abs=1e-9)
    assert row["effort_omega_rad2ps"] == pytest.approx(0.01 * 7.0, rel=1e-9)  # |omega|^2 x 7 s
    assert row["effort_speed_mps"] == pytest.approx(1.0, abs=1e-12)  # one step of 1 m/s
    assert row["time_saturated_s"] == pytest.approx(2.0, abs=1e-9)
    assert row["time_to_goal_s"] == 7.0


def test_link_metrics_and_absence() -> None:
    summary = pd.DataFrame(
        {
            "agent": ["A", "B"],
            "msgs_sent": [10, 10],
            "msgs_delivered": [8, 6],
            "msgs_dropped": [2, 3],
            "msgs_rejected": [0, 1],
            "mean_track_age_s": [0.2, 0.4],
        }
    )
    out = link_metrics(summary)
    assert out["delivery_ratio"] == pytest.approx(14.0 / 20.0, abs=1e-12)
    assert out["mean_track_age_s"] == pytest.approx(0.3, abs=1e-12)
    assert all(math.isnan(v) for v in link_metrics(summary[["agent"]]).values())


def test_model_deviation_of_offset_runs() -> None:
    t = DT * np.arange(50)
    a = np.stack([t, 0 * t, 0 * t], axis=1)
    kin = _states(t, {"A": a})
    six = _states(t, {"A": a + np.array([0.0, 3.0, 4.0]) * (t[:, None] / t[-1])})
    dev = model_deviation(kin, six).iloc[0]
    assert dev["max_deviation_m"] == pytest.approx(5.0, abs=1e-12)
    assert dev["final_deviation_m"] == pytest.approx(5.0, abs=1e-12)
    expected_rms = 5.0 * math.sqrt(np.mean((t / t[-1]) ** 2))
    assert dev["rms_deviation_m"] == pytest.approx(expected_rms, rel=1e-12)


def test_run_metrics_flat_record() -> None:
    df = _crossing(0.0)
    manifest = {
        "scenario": {
            "simulation": {"speed_policy": "flyable"},
            "agents": [
                {"id": "A", "radius_m": 1.0, "goal_m": [14.0, 0.0, 0.0], "aircraft": "c172p"},
                {"id": "B", "radius_m": 1.0, "goal_m": [2.0, 14.0, 0.0], "aircraft": "c172p"},
            ],
        }
    }
    summary = pd.DataFrame(
        {"agent": ["A", "B"], "arrived": [True, False], "arrival_time_s": [24.0, np.nan]}
    )
    out = run_metrics(df, summary, manifest)
    assert out["physical_scale"] == 1.0
    assert out["min_separation_m"] == pytest.approx(math.sqrt(2.0), abs=EXACT)
    assert out["min_separation_norm"] == pytest.approx(math.sqrt(2.0) / 2.0, abs=EXACT)
    assert out["los_dnf_count"] == 1
    assert out["los_dnf_pairs"] == 1
    assert out["los_nmac_count"] == 1  # 1.41 m < 152 m and 0 < 30 m
    assert out["arrived_fraction"] == 0.5
    assert out["time_to_goal_mean_s"] == 24.0
    assert math.isnan(out["delivery_ratio"])


def test_minima_only_at_physical_scale_dnf_clearance_always() -> None:
    df = _crossing(0.0)
    agents = [
        {"id": "A", "radius_m": 1.0, "goal_m": [14.0, 0.0, 0.0]},
        {"id": "B", "radius_m": 1.0, "goal_m": [2.0, 14.0, 0.0]},
    ]
    paper = {"scenario": {"simulation": {"speed_policy": "paper"}, "agents": agents}}
    summary = pd.DataFrame({"agent": ["A", "B"], "reached_goal": [True, True]})
    out = run_metrics(df, summary, paper)
    assert out["physical_scale"] == 0.0
    assert out["los_dnf_count"] == 1  # the DNF clearance is always evaluated
    for name in ("icao", "do365", "nmac"):
        assert math.isnan(out[f"los_{name}_count"]) and math.isnan(out[f"los_{name}_pairs"])
    assert "speed_policy paper" in physical_scale_reason(paper)
    flyable_no_profile = {"scenario": {"simulation": {"speed_policy": "flyable"}, "agents": agents}}
    assert "no aircraft profile for A, B" in physical_scale_reason(flyable_no_profile)


def test_outcomes_read_from_new_and_old_summaries() -> None:
    t = 0.1 * np.arange(11)
    pos = np.stack([t, 0 * t, 0 * t], axis=1)
    df = _states(t, {"A": pos})
    new = pd.DataFrame(
        {"agent": ["A"], "reached_goal": [True], "reach_time_s": [0.5], "settled": [False]}
    )
    row = agent_metrics(trajectories_from_states(df), {"A": [1.0, 0.0, 0.0]}, new).iloc[0]
    assert bool(row["reached_goal"]) and not bool(row["settled"])
    assert row["time_to_goal_s"] == 0.5
    old = pd.DataFrame({"agent": ["A"], "arrived": [True], "arrival_time_s": [0.7]})
    row = agent_metrics(trajectories_from_states(df), {"A": [1.0, 0.0, 0.0]}, old).iloc[0]
    assert bool(row["reached_goal"]) and bool(row["settled"]) and row["time_to_goal_s"] == 0.7


def test_peak_rates_and_saturated_fraction() -> None:
    t = 0.1 * np.arange(11)  # 1 s of active time (the last sample holds 0 s)
    pos = np.stack([t, 0 * t, 0 * t], axis=1)
    omega = {"A": np.where(t < 0.45, 0.3, 0.1)}
    u = {"A": np.where(t < 0.25, -2.0, 1.0)}
    df = _states(t, {"A": pos}, omega_azimuth_radps=omega, u_mps=u, saturated={"A": t < 0.25})
    row = agent_metrics(trajectories_from_states(df), {"A": [1.0, 0.0, 0.0]}).iloc[0]
    assert row["peak_omega_radps"] == pytest.approx(0.3, abs=1e-15)
    assert row["peak_u_mps"] == pytest.approx(2.0, abs=1e-15)
    assert row["saturated_fraction"] == pytest.approx(0.3, abs=1e-12)  # 3 of 10 periods


def test_pair_metrics_at_scale_keep_every_pair_that_loses_a_minimum() -> None:
    """Beyond all_pairs_max_agents only near pairs are evaluated; their rows equal the
    all-pairs rows, and every pair with a loss of any minimum (here the ICAO cylinder,
    whose reach exceeds 10 clearances of 1 m aircraft) is among them."""
    rng = np.random.default_rng(7)
    t = DT * np.arange(40)
    positions = {}
    for i in range(12):  # 12 aircraft flying +x, spread over 400 km: most pairs far apart
        start = rng.uniform(-200e3, 200e3, size=3) * np.array([1.0, 1.0, 0.0])
        positions[f"a{i}"] = start + np.outer(t, [200.0, 0.0, 0.0])
    # one pair inside the ICAO cylinder but 4 km (2,000 clearances) apart
    positions["near0"] = np.outer(t, [200.0, 0.0, 0.0])
    positions["near1"] = positions["near0"] + np.array([4000.0, 0.0, 100.0])
    trajectories = trajectories_from_states(_states(t, positions))
    radius = dict.fromkeys(trajectories.agents, 1.0)
    every = pair_metrics(trajectories, radius)
    scaled = pair_metrics(trajectories, radius, all_pairs_max_agents=2)
    assert len(every) == 14 * 13 // 2
    assert 1 <= len(scaled) < len(every)
    lost = every[(every["los_icao_count"] > 0) | (every["los_dnf_count"] > 0)]
    key = ["agent_a", "agent_b"]
    assert set(map(tuple, lost[key].to_numpy())) <= set(map(tuple, scaled[key].to_numpy()))
    assert ("near0", "near1") in set(map(tuple, scaled[key].to_numpy()))
    merged = scaled.merge(every, on=key, suffixes=("", "_all"))
    assert len(merged) == len(scaled)
    for column in scaled.columns.drop(key):
        np.testing.assert_array_equal(merged[column], merged[f"{column}_all"])
