"""Decentralisation as properties of the planner (architecture.md).

* changing agent j's goal leaves agent i's command bit-identical;
* changing agent j's truth while i's track row is unchanged leaves i's command bit-identical;
* planning all agents at once equals planning each alone (1e-12);
* permuting the agents permutes the commands.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import Observation, build_observations
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import FleetState
from atm_dnf.surveillance.tracks import TrackTable

BATCH_TOL = 1e-12  # batch vs single-agent planning
# Permuting re-orders the sum over neighbours: rounding differences of 1e-16 are
# amplified by the reference-rate difference (1 / 1e-6 step) to about 1e-10 rad/s.
PERMUTATION_RATE_TOL = 1e-8

PLANNERS = [
    pytest.param(DNFPlanner.from_params(PlannerParams(), 1.0, "paper"), id="product"),
    pytest.param(
        DNFPlanner.from_params(PlannerParams(collision_form="relations"), 1.0, "paper"),
        id="relations",
    ),
    pytest.param(
        DNFPlanner.from_params(PlannerParams(sensing_radius_m=0.5, X=0.3), 1.0, "paper"),
        id="product-sensing",
    ),
]


def _fleet(
    rng: np.random.Generator, n: int
) -> tuple[FleetState, np.ndarray, np.ndarray, np.ndarray]:
    pos = rng.uniform(-0.6, 0.6, (n, 3))
    ori = np.column_stack(
        [rng.uniform(-0.3, 0.3, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n)]
    )
    state = FleetState(pos, ori, rng.uniform(-0.5, 1.0, n))
    goal = rng.uniform(-0.6, 0.6, (n, 3))
    goal_att = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-3, 3, n)])
    return state, np.full(n, 0.04), goal, goal_att


def _obs(state: FleetState, radius, goal, goal_att) -> Observation:
    return build_observations(state, radius, goal, goal_att, TrackTable.from_truth(state, radius))


@pytest.mark.parametrize("planner", PLANNERS)
def test_changing_another_agents_goal_leaves_my_command_bit_identical(planner: DNFPlanner) -> None:
    rng = np.random.default_rng(1)
    state, radius, goal, goal_att = _fleet(rng, 6)
    base = planner.plan(_obs(state, radius, goal, goal_att))
    for j in range(6):
        goal2, att2 = goal.copy(), goal_att.copy()
        goal2[j] = rng.uniform(-0.6, 0.6, 3)
        att2[j] = [0.2, -1.0]
        out = planner.plan(_obs(state, radius, goal2, att2))
        others = np.arange(6) != j
        assert np.array_equal(out.u_mps[others], base.u_mps[others])
        assert np.array_equal(out.omega_radps[others], base.omega_radps[others])
        assert not np.array_equal(out.u_mps[j], base.u_mps[j]) or not np.array_equal(
            out.omega_radps[j], base.omega_radps[j]
        )


@pytest.mark.parametrize("planner", PLANNERS)
def test_changing_truth_behind_an_unchanged_track_row_leaves_my_command_bit_identical(
    planner: DNFPlanner,
) -> None:
    rng = np.random.default_rng(2)
    state, radius, goal, goal_att = _fleet(rng, 5)
    tracks = TrackTable.from_truth(state, radius)
    base = planner.plan(build_observations(state, radius, goal, goal_att, tracks))
    moved = state.copy()
    moved.position_m[3] += [0.1, -0.2, 0.05]  # j = 3's truth changes ...
    tracks_moved = TrackTable.from_truth(moved, radius)
    rows = tracks_moved.position_m.copy()
    rows[0] = tracks.position_m[0]  # ... but agent 0 has not heard of it
    tracks_mixed = replace(tracks_moved, position_m=rows)
    out = planner.plan(build_observations(moved, radius, goal, goal_att, tracks_mixed))
    assert np.array_equal(out.u_mps[0], base.u_mps[0])
    assert np.array_equal(out.omega_radps[0], base.omega_radps[0])


@pytest.mark.parametrize("planner", PLANNERS)
def test_planning_all_at_once_equals_planning_each_alone(planner: DNFPlanner) -> None:
    rng = np.random.default_rng(3)
    state, radius, goal, goal_att = _fleet(rng, 8)
    obs = _obs(state, radius, goal, goal_att)
    batch = planner.plan(obs)
    for i in range(8):
        alone = planner.plan(obs.select(i))
        assert alone.u_mps.shape == (1,)
        np.testing.assert_allclose(alone.u_mps[0], batch.u_mps[i], rtol=BATCH_TOL, atol=BATCH_TOL)
        np.testing.assert_allclose(
            alone.omega_radps[0], batch.omega_radps[i], rtol=BATCH_TOL, atol=BATCH_TOL
        )
        np.testing.assert_allclose(alone.phi[0], batch.phi[i], rtol=BATCH_TOL, atol=BATCH_TOL)


@pytest.mark.parametrize("planner", PLANNERS)
def test_permuting_agents_permutes_commands(planner: DNFPlanner) -> None:
    rng = np.random.default_rng(4)
    state, radius, goal, goal_att = _fleet(rng, 7)
    base = planner.plan(_obs(state, radius, goal, goal_att))
    perm = rng.permutation(7)
    state_p = FleetState(state.position_m[perm], state.orientation_rad[perm], state.speed_mps[perm])
    out = planner.plan(_obs(state_p, radius[perm], goal[perm], goal_att[perm]))
    # the neighbour order within a row changes, so sums are re-associated: not bits
    np.testing.assert_allclose(out.u_mps, base.u_mps[perm], rtol=BATCH_TOL, atol=BATCH_TOL)
    np.testing.assert_allclose(
        out.omega_radps,
        base.omega_radps[perm],
        rtol=PERMUTATION_RATE_TOL,
        atol=PERMUTATION_RATE_TOL,
    )
