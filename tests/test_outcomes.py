"""summary.csv outcomes: reached_goal, settled, their times, wrapped angle errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.summary import Tolerances, first_of_final_run, summarise_agents
from atm_dnf.scenario.loader import load_scenario

TOL_M = 0.02  # [m] position tolerance (the paper policy's 0.02 world radii)
TOL_RAD = math.radians(10.0)  # heading tolerance
T = 11  # log samples, 0.1 s apart


def _parked(heading_error_rad: float, elevation_offset_rad: float = 0.0):
    """Every agent of the seed scenario parked 0.005 m from its goal from t = 0.3 s on."""
    sc = load_scenario(scenarios_dir() / "seed_4agents.toml")
    n = sc.n_agents
    goal = np.array([a.goal_m for a in sc.agents])
    goal_att = np.array([a.goal_attitude_rad for a in sc.agents])
    t = 0.1 * np.arange(T)
    pos = np.repeat(goal[None] + 0.005, T, axis=0)
    pos[:3] += 1.0  # far away for the first three samples
    ori = np.zeros((T, n, 3))
    ori[:, :, 1] = goal_att[None, :, 0] + elevation_offset_rad
    ori[:, :, 2] = goal_att[None, :, 1] + heading_error_rad
    flags = np.zeros((T, n), dtype=bool)
    return summarise_agents(
        sc,
        t,
        pos,
        ori,
        ~flags,
        flags,
        np.zeros(n, dtype=int),
        np.full(n, np.nan),
        Tolerances(np.full(n, TOL_M), TOL_RAD),
    )


def test_parked_near_the_goal_with_a_heading_error_reached_but_not_settled() -> None:
    df = _parked(heading_error_rad=math.radians(25.0))
    assert df["reached_goal"].all()
    assert np.allclose(df["reach_time_s"], 0.3, atol=1e-12)
    assert not df["settled"].any() and df["settle_time_s"].isna().all()
    assert (df["arrived"] == df["settled"]).all()  # arrived is exactly settled
    assert np.allclose(df["final_azimuth_error_rad"], math.radians(25.0), atol=1e-12)


@pytest.mark.parametrize("turns", [1, -1, 2, -3])
def test_an_elevation_error_of_whole_turns_counts_as_zero(turns: int) -> None:
    df = _parked(heading_error_rad=0.0, elevation_offset_rad=2.0 * math.pi * turns)
    assert df["settled"].all()
    assert np.allclose(df["settle_time_s"], 0.3, atol=1e-12)
    assert np.allclose(df["final_elevation_error_rad"], 0.0, atol=1e-9)


def test_first_of_final_run() -> None:
    assert first_of_final_run(np.array([True, False, True, True])) == 2
    assert first_of_final_run(np.array([True, True])) == 0
    assert first_of_final_run(np.array([True, False])) == -1
    assert first_of_final_run(np.array([], dtype=bool)) == -1
