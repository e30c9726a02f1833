"""Neighbour lists: with a sensing radius the planner sees only the tracks that can affect it.

* The lists the k-d tree finds are exactly the tracks within the radius (brute force);
* planning from the radius-limited lists equals planning from every track
  (the dense evaluation) within 1e-12, for every variant with a sensing radius
  whose planner limits the lists (product form), on the truth and track-table paths;
* the relations form and the baselines ask for every track.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from atm_dnf.planners.baselines import BaselineSettings, StraightToGoal
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import ObservationBuilder
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import FleetState
from atm_dnf.surveillance.tracks import TrackTable

DENSE_TOL = 1e-12  # relative (u, Phi, V); omega relative above 1 rad/s
N_AGENTS = 300


def _fleet(rng: np.random.Generator, n: int, world_m: float) -> tuple[FleetState, ...]:
    pos = rng.uniform(-0.7, 0.7, (n, 3)) * world_m
    ori = np.column_stack(
        [rng.uniform(-0.3, 0.3, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n)]
    )
    active = rng.random(n) > 0.05
    state = FleetState(pos, ori, rng.uniform(0.1, 1.0, n) * world_m, active)
    goal = rng.uniform(-0.6, 0.6, (n, 3)) * world_m
    goal_att = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-3, 3, n)])
    radius = rng.uniform(0.005, 0.015, n) * world_m
    return state, radius, goal, goal_att


SENSING_VARIANTS = [
    pytest.param(f_form, workspace, policy, world, id=f"{f_form}-{workspace}-{policy}-R{world:g}")
    for f_form, workspace, policy, world in itertools.product(
        ["cubic", "quintic"], ["paper", "smooth"], ["paper", "flyable"], [1.0, 6000.0]
    )
]


def _assert_close(a, b) -> None:
    for name in ("u_mps", "phi", "lyapunov_terms"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.all(np.abs(x - y) <= DENSE_TOL * np.abs(y)), name
    scale = np.maximum(np.abs(b.omega_radps), 1.0)
    assert np.all(np.abs(a.omega_radps - b.omega_radps) <= DENSE_TOL * scale)
    assert np.array_equal(a.guard_active, b.guard_active)


@pytest.mark.parametrize(("f_form", "workspace", "policy", "world"), SENSING_VARIANTS)
def test_radius_limited_lists_plan_as_the_dense_evaluation(f_form, workspace, policy, world):
    rng = np.random.default_rng(31)
    state, radius, goal, goal_att = _fleet(rng, N_AGENTS, world)
    params = PlannerParams(
        sensing_radius_m=0.15 * world, X=0.3, f_form=f_form, workspace_form=workspace
    )
    planner = DNFPlanner.from_params(params, world, policy)
    assert planner.neighbour_radius_m is not None
    limited = ObservationBuilder(radius, goal, goal_att, None, planner.neighbour_radius_m)
    dense = ObservationBuilder(radius, goal, goal_att, None, None)
    near = limited.from_truth(state, state, radius)
    every = dense.from_truth(state, state, radius)
    assert near.n_entries < every.n_entries / 4  # the radius does cut the lists
    _assert_close(planner.plan(near), planner.plan(every))
    tracks = TrackTable.from_truth(state, radius)
    _assert_close(planner.plan(limited.from_tracks(state, tracks)), planner.plan(every))


@pytest.mark.parametrize("path", ["truth", "truth-copy", "tracks"])
def test_lists_hold_exactly_the_tracks_within_the_radius(path: str) -> None:
    rng = np.random.default_rng(5)
    state, radius, goal, goal_att = _fleet(rng, 200, 1.0)
    reach = 0.2
    builder = ObservationBuilder(radius, goal, goal_att, None, reach)
    tracks = TrackTable.from_truth(state, radius)
    if path == "truth":  # own state is the truth: one k-d tree
        obs = builder.from_truth(state, state, radius)
    elif path == "truth-copy":  # two k-d trees
        obs = builder.from_truth(state.copy(), state, radius)
    else:
        obs = builder.from_tracks(state, tracks)
    gap = np.linalg.norm(state.position_m[:, None, :] - state.position_m[None, :, :], axis=2)
    for i in range(200):
        expected = [
            j
            for j in range(200)
            if j != i and state.active[i] and state.active[j] and gap[i, j] <= reach
        ]
        listed = obs.nbr_track[obs.nbr_indptr[i] : obs.nbr_indptr[i + 1]]
        assert listed.tolist() == expected
    rows = obs.entry_agent()
    assert np.array_equal(obs.nbr_position_m, state.position_m[obs.nbr_track])
    assert np.array_equal(obs.nbr_radius_m, radius[obs.nbr_track])
    assert np.all(rows != obs.nbr_track)


def test_relations_form_and_baselines_ask_for_every_track() -> None:
    relations = PlannerParams(collision_form="relations", sensing_radius_m=0.5)
    assert DNFPlanner.from_params(relations, 1.0, "paper").neighbour_radius_m is None
    assert DNFPlanner.from_params(PlannerParams(), 1.0, "paper").neighbour_radius_m is None
    product = DNFPlanner.from_params(PlannerParams(sensing_radius_m=300.0), 6000.0, "paper")
    assert product.neighbour_radius_m == pytest.approx(300.0 + 6000.0 * 1e-4, rel=1e-12)
    straight = StraightToGoal(BaselineSettings(1.0, "paper", (2.0, 2.0, 2.0), 0.5, 4.0))
    assert straight.neighbour_radius_m == 0.0


def test_selecting_agents_keeps_their_lists() -> None:
    rng = np.random.default_rng(8)
    state, radius, goal, goal_att = _fleet(rng, 30, 1.0)
    obs = ObservationBuilder(radius, goal, goal_att, None, 0.4).from_truth(state, state, radius)
    picked = np.array([3, 17, 4, 29])
    sub = obs.select(picked)
    for row, i in enumerate(picked):
        a, b = obs.nbr_indptr[i], obs.nbr_indptr[i + 1]
        c, d = sub.nbr_indptr[row], sub.nbr_indptr[row + 1]
        assert np.array_equal(sub.nbr_track[c:d], obs.nbr_track[a:b])
        assert np.array_equal(sub.nbr_velocity_mps[c:d], obs.nbr_velocity_mps[a:b])
    assert np.array_equal(sub.position_m, obs.position_m[picked])
