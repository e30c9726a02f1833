"""No NaN or infinity ever reaches the dynamics.

Covers P_i passing through 0 (heading exactly perpendicular to the gradient,
and exactly along it with neighbours pushing), agents touching, agents at the
goal, agents starting on or across the workspace boundary, and random states.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from atm_dnf.planners.dnf.oracle import OracleDNFPlanner
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.dnf.potential import evaluate_potential
from atm_dnf.planners.observation import build_observations
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.state import FleetState, forward_unit_vector
from atm_dnf.surveillance.tracks import TrackTable

PLANNER = DNFPlanner.from_params(PlannerParams(), 1.0, "paper")
U_BOUND = PLANNER.gains.u_bound  # [radii/s]


def _plan(pos, ori, speed, goal, goal_att, radius=0.05):
    state = FleetState(np.asarray(pos, float), np.asarray(ori, float), np.asarray(speed, float))
    n = state.n_agents
    r = np.full(n, radius)
    obs = build_observations(
        state,
        r,
        np.asarray(goal, float),
        np.asarray(goal_att, float),
        TrackTable.from_truth(state, r),
    )
    return PLANNER, obs, PLANNER.plan(obs)


def _finite(out) -> bool:
    return bool(np.all(np.isfinite(out.u_mps)) and np.all(np.isfinite(out.omega_radps)))


def test_heading_perpendicular_to_the_gradient_gives_a_bounded_speed() -> None:
    pos = [[-0.5, 0.0, 0.0], [0.2, 0.05, 0.0]]
    goal = [[0.5, 0.0, 0.0], [-0.5, 0.3, 0.0]]
    planner, obs, _ = _plan(pos, np.zeros((2, 3)), [0.0, 1.0], goal, np.zeros((2, 2)))
    x = OracleDNFPlanner(planner).normalise(obs)
    gd = forward_unit_vector(x.goal_angles[:, 0], x.goal_angles[:, 1])
    grad = evaluate_potential(
        x.q, x.r, x.q_goal, gd, x.q_nbr, x.r_nbr, x.valid, planner.potential
    ).grad_own[0]
    # turn agent 0 so that its forward axis is exactly normal to its gradient: P_0 = 0
    perp = np.cross(grad, [0.0, 0.0, 1.0])
    azimuth = np.arctan2(perp[1], perp[0])
    ori = np.array([[0.0, 0.0, azimuth], [0.0, 0.0, np.pi]])
    _, _, out = _plan(pos, ori, [0.0, 1.0], goal, np.zeros((2, 2)))
    assert _finite(out)
    assert abs(out.u_mps[0]) <= U_BOUND


def test_contact_and_goal_give_finite_commands() -> None:
    pos = [[0.0, 0.0, 0.0], [0.09, 0.0, 0.0], [0.5, 0.5, 0.0]]
    goal = [[0.3, 0.0, 0.0], [0.0, 0.3, 0.0], [0.5, 0.5, 0.0]]  # agent 2 sits on its goal
    _, _, out = _plan(pos, np.zeros((3, 3)), [0.5, 0.5, 0.0], goal, np.zeros((3, 2)))
    assert _finite(out)
    assert out.u_mps[0] == 0.0 and out.u_mps[1] == 0.0  # in contact: no motion command
    assert out.phi[0] == 1.0


@pytest.mark.parametrize("radius_fraction", [0.999, 1.0, 1.02])
def test_starting_on_or_across_the_boundary_gives_finite_commands(radius_fraction: float) -> None:
    centre = radius_fraction * (1.0 - 0.05)
    pos = [[centre, 0.0, 0.0], [-0.5, 0.0, 0.0]]
    _, _, out = _plan(
        pos,
        [[0, 0, np.pi], [0, 0, 0]],
        [0.0, 0.0],
        [[-0.5, 0.3, 0], [0.5, 0.3, 0]],
        np.zeros((2, 2)),
    )
    assert _finite(out)
    assert out.u_mps[0] != 0.0  # driven back inside, not frozen


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.integers(min_value=2, max_value=6),
    st.integers(min_value=0, max_value=2**31 - 1),
    st.floats(min_value=0.01, max_value=0.2),
)
def test_random_states_give_finite_bounded_commands(n: int, seed: int, radius: float) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-0.99, 0.99, (n, 3))
    ori = np.column_stack(
        [rng.uniform(-3, 3, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-3.2, 3.2, n)]
    )
    _, _, out = _plan(
        pos,
        ori,
        rng.uniform(-5, 5, n),
        rng.uniform(-0.9, 0.9, (n, 3)),
        np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-3.2, 3.2, n)]),
        radius,
    )
    assert _finite(out)
    assert np.all(np.abs(out.u_mps) <= U_BOUND)


def test_a_run_starting_at_the_boundary_never_feeds_nan_to_the_dynamics() -> None:
    """Three agents start with their spheres touching or crossing the boundary (0.5 s, 1 kHz)."""
    agents = (
        AgentSpec("B1", 0.05, (0.95, 0.0, 0.0), (0.0, 0.0, np.pi), (-0.5, 0.0, 0.0), (0.0, np.pi)),
        AgentSpec(
            "B2",
            0.05,
            (0.0, 0.97, 0.0),
            (0.0, 0.0, -np.pi / 2),
            (0.0, -0.5, 0.1),
            (0.0, -np.pi / 2),
        ),
        AgentSpec(
            "B3",
            0.05,
            (-0.6, -0.6, -0.37),
            (0.0, 0.0, np.pi / 4),
            (0.5, 0.5, 0.0),
            (0.0, np.pi / 4),
        ),
    )
    scenario = Scenario(
        name="boundary",
        world=World(1.0),
        simulation=SimulationSettings(duration_s=0.5, physics_hz=1000, planner_hz=1000, log_hz=100),
        planner=PlannerParams(),
        surveillance=SurveillanceSettings(),
        agents=agents,
    )
    result = Simulation(scenario).run()  # the FlightModel refuses non-finite commands
    assert result.status == "ok", result.reason
    assert np.all(np.isfinite(result.u_mps)) and np.all(np.isfinite(result.omega_radps))
    assert np.all(np.isfinite(result.position_m))
