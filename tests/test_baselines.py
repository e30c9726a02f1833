"""Baseline resolvers ("none", "mvp"): decentralisation properties and MVP numbers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from atm_dnf.generators import generate
from atm_dnf.planners.baselines import (
    BaselineSettings,
    ModifiedVoltagePotential,
    MVPSettings,
    StraightToGoal,
    make_baseline_planner,
    mvp_resolution,
)
from atm_dnf.planners.observation import Observation, build_observations
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import FleetState
from atm_dnf.surveillance.tracks import TrackTable

MVP_DEFAULTS = MVPSettings.from_params(PlannerParams())
BATCH_TOL = 1e-12  # [-] batch vs alone, permutation (relative to the command scale)
MVP_TOL = 1e-12  # [m/s] hand-computed MVP resolution


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


def _fleet(
    rng: np.random.Generator, n: int
) -> tuple[FleetState, np.ndarray, np.ndarray, np.ndarray]:
    """Random fleet converging on the centre of a 1-unit world (conflicts likely)."""
    pos = rng.uniform(-0.6, 0.6, size=(n, 3))
    pos[:, 2] *= 0.2
    to_centre = -pos
    az = np.arctan2(to_centre[:, 1], to_centre[:, 0]) + rng.normal(0, 0.2, n)
    el = rng.normal(0.0, 0.05, n)
    orient = np.stack([rng.normal(0, 0.1, n), el, az], axis=1)
    speed = rng.uniform(0.3, 0.6, n)
    goal = -pos + rng.normal(0, 0.05, size=(n, 3))
    goal_att = np.stack([np.zeros(n), az], axis=1)
    radius = np.full(n, 0.05)
    return FleetState(pos, orient, speed), goal, goal_att, radius


def _obs(
    state: FleetState, goal: np.ndarray, goal_att: np.ndarray, radius: np.ndarray
) -> Observation:
    return build_observations(state, radius, goal, goal_att, TrackTable.from_truth(state, radius))


def _planners(world_radius_m: float = 1.0) -> list[StraightToGoal | ModifiedVoltagePotential]:
    settings = BaselineSettings(world_radius_m, "paper", (2.0, 2.0, 2.0), 0.5, 4.0)
    return [
        StraightToGoal(settings),
        ModifiedVoltagePotential(settings, MVP_DEFAULTS),
        ModifiedVoltagePotential(
            settings, dataclasses.replace(MVP_DEFAULTS, vertical=True, lookahead_s=3.0)
        ),
    ]


def _commands(planner, obs: Observation) -> np.ndarray:
    out = planner.plan(obs)
    return np.concatenate([out.u_mps[:, None], out.omega_radps], axis=1)


@pytest.mark.parametrize("planner_index", [0, 1, 2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_other_goal_leaves_command_bit_identical(planner_index: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    state, goal, goal_att, radius = _fleet(rng, 5)
    planner = _planners()[planner_index]
    base = _commands(planner, _obs(state, goal, goal_att, radius))
    goal2 = goal.copy()
    goal2[3] += np.array([0.3, -0.2, 0.1])
    changed = _commands(planner, _obs(state, goal2, goal_att, radius))
    others = np.arange(5) != 3
    assert np.array_equal(base[others], changed[others])
    assert not np.array_equal(base[3], changed[3])


@pytest.mark.parametrize("planner_index", [0, 1, 2])
def test_batch_equals_each_alone(planner_index: int) -> None:
    rng = np.random.default_rng(7)
    state, goal, goal_att, radius = _fleet(rng, 6)
    obs = _obs(state, goal, goal_att, radius)
    planner = _planners()[planner_index]
    batch = _commands(planner, obs)
    alone = np.concatenate([_commands(planner, obs.select(i)) for i in range(6)])
    scale = np.max(np.abs(batch)) + 1.0
    assert np.max(np.abs(batch - alone)) <= BATCH_TOL * scale


@pytest.mark.parametrize("planner_index", [0, 1, 2])
def test_permuting_agents_permutes_commands(planner_index: int) -> None:
    rng = np.random.default_rng(11)
    state, goal, goal_att, radius = _fleet(rng, 6)
    planner = _planners()[planner_index]
    base = _commands(planner, _obs(state, goal, goal_att, radius))
    perm = rng.permutation(6)
    permuted_state = FleetState(
        state.position_m[perm], state.orientation_rad[perm], state.speed_mps[perm]
    )
    permuted = _commands(planner, _obs(permuted_state, goal[perm], goal_att[perm], radius[perm]))
    scale = np.max(np.abs(base)) + 1.0
    assert np.max(np.abs(permuted - base[perm])) <= BATCH_TOL * scale


def test_invalid_track_makes_agent_independent_of_that_neighbour() -> None:
    rng = np.random.default_rng(3)
    state, goal, goal_att, radius = _fleet(rng, 4)
    planner = _planners()[2]
    tracks = TrackTable.from_truth(state, radius)
    valid = tracks.valid.copy()
    valid[0, 2] = False  # agent 0 has no track of agent 2
    blind = dataclasses.replace(tracks, valid=valid)
    base = _commands(planner, build_observations(state, radius, goal, goal_att, blind))
    moved = state.copy()
    moved.position_m[2] = moved.position_m[0] + np.array([0.05, 0.0, 0.0])
    tracks2 = TrackTable.from_truth(moved, radius)
    tracks2 = dataclasses.replace(tracks2, valid=valid)
    # agent 0's own row is unchanged apart from the (invalid) slot of agent 2
    after = _commands(planner, build_observations(moved, radius, goal, goal_att, tracks2))
    assert np.array_equal(base[0], after[0])


def test_none_points_at_goal_with_zero_rates_when_aligned() -> None:
    state = FleetState(np.array([[-0.8, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.0]]), np.array([0.4]))
    goal = np.array([[0.8, 0.0, 0.0]])
    obs = _obs(state, goal, np.zeros((1, 2)), np.array([0.05]))
    out = _planners()[0].plan(obs)
    assert out.u_mps[0] == pytest.approx(0.4, abs=1e-15)  # own speed kept
    assert np.all(out.omega_radps == 0.0)
    # near the goal the speed is gain x distance
    near = FleetState(np.array([[0.75, 0.0, 0.0]]), np.zeros((1, 3)), np.array([0.4]))
    out = _planners()[0].plan(_obs(near, goal, np.zeros((1, 2)), np.array([0.05])))
    assert out.u_mps[0] == pytest.approx(4.0 * 0.05, rel=1e-12)


def test_mvp_resolution_matches_hand_computation() -> None:
    """Offset head-on: own north at 1 m/s, intruder 10 m north, 3 m east, south at 1 m/s."""
    own = FleetState(np.zeros((1, 3)), np.zeros((1, 3)), np.array([1.0]))
    obs = Observation(
        position_m=own.position_m,
        orientation_rad=own.orientation_rad,
        speed_mps=own.speed_mps,
        radius_m=np.array([2.5]),
        goal_m=np.array([[100.0, 0.0, 0.0]]),
        goal_attitude_rad=np.zeros((1, 2)),
        nbr_indptr=np.array([0, 1]),
        nbr_track=np.array([1]),
        nbr_position_m=np.array([[10.0, 3.0, 0.0]]),
        nbr_velocity_mps=np.array([[math.cos(math.pi), math.sin(math.pi), 0.0]]),
        nbr_radius_m=np.array([2.5]),
        min_speed_mps=np.array([np.nan]),
        max_speed_mps=np.array([np.nan]),
    )
    # by hand: vrel = (-2, 0), tcpa = 5 s, dcpa = (0, 3), rpz = 5, R = 5.25, dist = sqrt(109)
    dist = math.sqrt(109.0)
    r_res = 1.05 * 5.0
    erratum = math.cos(math.asin(r_res / dist) - math.asin(3.0 / dist))
    push = (r_res / erratum - 3.0) / (5.0 * 3.0)
    expected = np.array([0.0, -push * 3.0, 0.0])  # own moves west, away from the intruder
    v_own = np.array([[1.0, 0.0, 0.0]])
    got = mvp_resolution(obs, v_own, MVP_DEFAULTS)[0]
    assert np.max(np.abs(got - expected)) <= MVP_TOL
    # beyond the look-ahead there is no conflict, hence no resolution
    assert np.all(
        mvp_resolution(obs, v_own, dataclasses.replace(MVP_DEFAULTS, lookahead_s=1.0)) == 0.0
    )
    # intruder 20 m above with the default half-height 5 m: no conflict
    high = dataclasses.replace(obs, nbr_position_m=np.array([[10.0, 3.0, -20.0]]))
    assert np.all(mvp_resolution(high, v_own, MVP_DEFAULTS) == 0.0)


def test_mvp_head_on_both_turn_the_same_way() -> None:
    """Exact head-on: each aircraft turns to its own right (or both left), never into each other."""
    enc = generate("head_on", 1, 0, {"heading_deg": 0.0})[0].scenario
    sc = dataclasses.replace(enc, planner=dataclasses.replace(enc.planner, resolver="mvp"))
    planner = make_baseline_planner(sc)
    pos = np.array([a.position_m for a in sc.agents])
    orient = np.array([a.attitude_rad for a in sc.agents])
    state = FleetState(pos, orient, np.array([a.speed_mps for a in sc.agents]))
    goal = np.array([a.goal_m for a in sc.agents])
    goal_att = np.array([a.goal_attitude_rad for a in sc.agents])
    radius = np.array([a.radius_m for a in sc.agents])
    out = planner.plan(_obs(state, goal, goal_att, radius))
    az_rate = out.omega_radps[:, 2]
    assert np.all(np.abs(az_rate) > 0.0)
    assert np.sign(az_rate[0]) == np.sign(az_rate[1])


# compiled baselines against their numpy oracle: u relative, omega relative above 1 rad/s
ORACLE_TOL = 1e-12
N_ORACLE = 1000


@pytest.mark.parametrize("policy", ["paper", "flyable"])
@pytest.mark.parametrize("variant", ["none", "mvp", "mvp-vertical-zones"])
def test_compiled_baselines_agree_with_the_numpy_oracle(policy: str, variant: str) -> None:
    rng = np.random.default_rng(11)
    state, goal, goal_att, radius = _fleet(rng, N_ORACLE)
    state.speed_mps[::13] = 0.0  # at rest: cruise speed
    goal[::17] = state.position_m[::17] + rng.normal(0, 0.01, size=goal[::17].shape)  # at goal
    state.position_m[1::29, 2] = state.position_m[0::29, 2][: len(state.position_m[1::29])]
    settings = BaselineSettings(1.0, policy, (2.0, 1.5, 0.7), 0.5, 4.0)
    if variant == "none":
        planner: StraightToGoal | ModifiedVoltagePotential = StraightToGoal(settings)
    elif variant == "mvp":
        planner = ModifiedVoltagePotential(settings, MVP_DEFAULTS)
    else:
        zones = dataclasses.replace(
            MVP_DEFAULTS, vertical=True, rpz_m=0.08, hpz_m=0.02, lookahead_s=2.0
        )
        planner = ModifiedVoltagePotential(settings, zones)
    tracks = TrackTable.from_truth(state, radius)
    valid = tracks.valid & (rng.random(tracks.valid.shape) > 0.1)
    envelope_lo = np.where(rng.random(N_ORACLE) < 0.5, 0.35, np.nan)
    obs = dataclasses.replace(
        build_observations(state, radius, goal, goal_att, dataclasses.replace(tracks, valid=valid)),
        min_speed_mps=envelope_lo,
        max_speed_mps=np.full(N_ORACLE, 0.5),
    )
    got, expected = planner.plan(obs), planner.oracle_plan(obs)
    assert np.all(np.abs(got.u_mps - expected.u_mps) <= ORACLE_TOL * np.abs(expected.u_mps))
    scale = np.maximum(np.abs(expected.omega_radps), 1.0)
    assert np.all(np.abs(got.omega_radps - expected.omega_radps) <= ORACLE_TOL * scale)
    if variant != "none":
        resolved = np.linalg.norm(
            mvp_resolution(obs, state.speed_mps[:, None] * 0.0, planner.mvp), axis=1
        )  # type: ignore[union-attr]
        assert np.count_nonzero(resolved) > 0
