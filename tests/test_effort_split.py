"""The DNF's control effort split into feedback and feed-forward parts (issue: studies).

(3b), (3c): omega_2 = -k_phi2 (phi_2 - phi_hat_2) + d/dt phi_hat_2, likewise omega_3, and
omega_1 = -k_phi1 (phi_1 - phi_hat_1) (no feed-forward). The planner reports the d/dt
phi_hat part; states.csv logs it; the metrics integrate both parts with the definition
of the total effort.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from analysis.metrics import agent_metrics, trajectories_from_states
from atm_dnf.paths import scenarios_dir
from atm_dnf.planners.dnf import kernels
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import build_observations
from atm_dnf.run.execute import execute_run
from atm_dnf.run.factory import agent_radii
from atm_dnf.run.simulation import initial_fleet_state
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import wrap_angle
from atm_dnf.surveillance.tracks import TrackTable

SPLIT_TOL = 1e-12  # [rad/s] the feedback part is the law's first term, same arithmetic
AXES = ("bank", "elevation", "azimuth")


def _short(name: str, **planner: Any) -> Scenario:
    sc = load_scenario(scenarios_dir() / name)
    sim = dataclasses.replace(sc.simulation, duration_s=2.0)
    return dataclasses.replace(
        sc, simulation=sim, planner=dataclasses.replace(sc.planner, **planner)
    )


def test_the_feedback_part_is_the_laws_first_term() -> None:
    """omega - feedforward = -k_phi (phi - phi_hat) on every axis, at a real observation."""
    sc = _short("seed_4agents.toml")
    state = initial_fleet_state(sc, None)
    radius = agent_radii(sc)
    goal = np.array([a.goal_m for a in sc.agents], dtype=float)
    goal_att = np.array([a.goal_attitude_rad for a in sc.agents], dtype=float)
    obs = build_observations(state, radius, goal, goal_att, TrackTable.from_truth(state, radius))
    planner = DNFPlanner.from_scenario(sc)
    out = planner.plan(obs)
    _, _, diag = planner.diagnostics(obs)
    assert out.omega_feedforward_radps is not None
    feedback = out.omega_radps - out.omega_feedforward_radps
    k1, k2, k3 = sc.planner.k_phi
    hats = (diag[kernels.D_HAT_BANK], diag[kernels.D_HAT_EL], diag[kernels.D_HAT_AZ])
    for axis, (k, hat) in enumerate(zip((k1, k2, k3), hats, strict=True)):
        expected = -k * wrap_angle(state.orientation_rad[:, axis] - hat)
        np.testing.assert_allclose(feedback[:, axis], expected, rtol=0, atol=SPLIT_TOL)
    np.testing.assert_array_equal(out.omega_feedforward_radps[:, 0], 0.0)
    assert np.any(out.omega_feedforward_radps[:, 1:] != 0.0)


@pytest.mark.parametrize("resolver", ["dnf", "mvp"])
def test_states_csv_logs_the_split_and_the_metrics_integrate_it(
    resolver: str, tmp_path: Path
) -> None:
    sc = _short("headon_2agents.toml", resolver=resolver)
    outcome = execute_run(sc, tmp_path / resolver, plots=False)
    states = pd.read_csv(outcome.out_dir / "states.csv")
    ff = states[[f"omega_feedforward_{a}_radps" for a in AXES]].to_numpy()
    metrics = agent_metrics(trajectories_from_states(states), {a.id: a.goal_m for a in sc.agents})
    if resolver == "dnf":
        assert np.all(np.isfinite(ff)) and np.any(ff[:, 1:] != 0.0)
        np.testing.assert_array_equal(ff[:, 0], 0.0)  # (3b) has no feed-forward term
        assert (metrics["effort_feedforward_rad2ps"] > 0.0).all()
    else:  # the baselines steer by feedback alone
        np.testing.assert_array_equal(ff, 0.0)
        np.testing.assert_array_equal(metrics["effort_feedforward_rad2ps"], 0.0)
        np.testing.assert_allclose(
            metrics["effort_feedback_rad2ps"], metrics["effort_omega_rad2ps"], rtol=1e-12
        )
