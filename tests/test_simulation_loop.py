"""The simulation loop's fast paths give the same bits as the plain formulas they replace."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.planners.observation import Observation, ObservationBuilder, build_observations
from atm_dnf.run.capture import CaptureRule, hold_goal_commands
from atm_dnf.state import AZIMUTH, Commands, Envelope, FleetState, forward_unit_vector, wrap_angle
from atm_dnf.surveillance.tracks import IdealSurveillance, TrackTable, TruthTracks

FIELDS = [
    "position_m",
    "orientation_rad",
    "speed_mps",
    "radius_m",
    "goal_m",
    "goal_attitude_rad",
    "nbr_indptr",
    "nbr_track",
    "nbr_position_m",
    "nbr_velocity_mps",
    "nbr_radius_m",
    "min_speed_mps",
    "max_speed_mps",
]


def _fleet(rng: np.random.Generator, n: int, inactive: tuple[int, ...] = ()) -> FleetState:
    active = np.ones(n, dtype=bool)
    active[list(inactive)] = False
    return FleetState(
        rng.normal(size=(n, 3)) * 100.0,
        rng.normal(size=(n, 3)),
        rng.uniform(20.0, 60.0, size=n),
        active,
    )


def _envelope(n: int) -> Envelope:
    one = np.ones(n)
    return Envelope(20 * one, 50 * one, 60 * one, one, one, one, one, one, one)


def _reference_observations(
    own: FleetState,
    radius: np.ndarray,
    goal: np.ndarray,
    goal_att: np.ndarray,
    tracks: TrackTable,
    envelope: Envelope | None,
) -> Observation:
    """The neighbour lists written out plainly: agent by agent, column by column."""
    n = own.n_agents
    velocity = tracks.speed_mps[:, :, None] * forward_unit_vector(
        tracks.orientation_rad[:, :, 1], tracks.orientation_rad[:, :, 2]
    )
    indptr, track = [0], []
    for i in range(n):
        for j in range(tracks.n_tracks):
            if own.active[i] and j != i and tracks.valid[i, j]:
                track.append(j)
        indptr.append(len(track))
    rows = np.repeat(np.arange(n), np.diff(indptr))
    cols = np.array(track, dtype=np.int64)
    return Observation(
        own.position_m,
        own.orientation_rad,
        own.speed_mps,
        np.asarray(radius, dtype=float),
        np.asarray(goal, dtype=float),
        np.asarray(goal_att, dtype=float),
        np.array(indptr, dtype=np.int64),
        cols,
        tracks.position_m[rows, cols],
        velocity[rows, cols],
        tracks.radius_m[rows, cols],
        np.full(n, np.nan) if envelope is None else envelope.min_speed_mps,
        np.full(n, np.nan) if envelope is None else envelope.max_speed_mps,
    )


def _assert_same(a: Observation, b: Observation) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.dtype == y.dtype, name
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name


@pytest.mark.parametrize("n", [1, 2, 4, 9])
@pytest.mark.parametrize("with_envelope", [False, True])
def test_builder_from_truth_equals_the_track_table_path(n: int, with_envelope: bool) -> None:
    rng = np.random.default_rng(n)
    state = _fleet(rng, n, inactive=(0,) if n > 2 else ())
    radius = rng.uniform(1.0, 5.0, size=n)
    goal, goal_att = rng.normal(size=(n, 3)), rng.normal(size=(n, 2))
    envelope = _envelope(n) if with_envelope else None
    builder = ObservationBuilder(radius, goal, goal_att, envelope)
    expected = _reference_observations(
        state, radius, goal, goal_att, TrackTable.from_truth(state, radius), envelope
    )
    for _ in range(2):  # the second call uses the cached slots
        _assert_same(builder.from_truth(state, state, radius), expected)
    _assert_same(
        build_observations(
            state, radius, goal, goal_att, TrackTable.from_truth(state, radius), envelope
        ),
        expected,
    )


def test_builder_from_truth_with_other_receivers_flags() -> None:
    rng = np.random.default_rng(5)
    truth = _fleet(rng, 5, inactive=(1,))
    own = replace(truth, active=np.array([True, True, False, True, True]))
    radius = np.full(5, 2.0)
    goal, goal_att = np.zeros((5, 3)), np.zeros((5, 2))
    expected = _reference_observations(
        own, radius, goal, goal_att, TrackTable.from_truth(truth, radius), None
    )
    _assert_same(
        ObservationBuilder(radius, goal, goal_att).from_truth(own, truth, radius), expected
    )


@pytest.mark.parametrize("n, extra", [(1, 2), (3, 0), (4, 1), (6, 3)])
def test_builder_from_tracks_equals_fancy_indexing(n: int, extra: int) -> None:
    rng = np.random.default_rng(10 * n + extra)
    m = n + extra
    own = _fleet(rng, n, inactive=(n - 1,) if n > 1 else ())
    tracks = TrackTable(
        rng.normal(size=(n, m, 3)),
        rng.normal(size=(n, m, 3)),
        rng.normal(size=(n, m)),
        rng.uniform(1.0, 3.0, size=(n, m)),
        rng.uniform(0.0, 2.0, size=(n, m)),
        rng.uniform(size=(n, m)) < 0.7,
    )
    radius, goal, goal_att = np.ones(n), rng.normal(size=(n, 3)), rng.normal(size=(n, 2))
    builder = ObservationBuilder(radius, goal, goal_att)
    expected = _reference_observations(own, radius, goal, goal_att, tracks, None)
    _assert_same(builder.from_tracks(own, tracks), expected)
    _assert_same(builder.from_tracks(own, tracks), expected)


def test_ideal_surveillance_truth_tracks_stand_for_its_table() -> None:
    rng = np.random.default_rng(2)
    state = _fleet(rng, 4, inactive=(2,))
    radius = np.array([1.0, 2.0, 3.0, 4.0])
    sv = IdealSurveillance(radius)
    sv.reset(state, 0.0)
    sv.update(1, 0.1, state)
    perfect = sv.truth_tracks(0.1)
    assert isinstance(perfect, TruthTracks) and perfect.truth is state
    table, direct = perfect.table(), sv.tracks(0.1)
    for name in ["position_m", "orientation_rad", "speed_mps", "radius_m", "age_s", "valid"]:
        assert np.array_equal(getattr(table, name), getattr(direct, name)), name


def test_truth_tracks_are_off_when_tracks_is_replaced() -> None:
    class Blurred(IdealSurveillance):
        def tracks(self, t_s: float) -> TrackTable:
            table = super().tracks(t_s)
            return replace(table, position_m=table.position_m + 1.0)

    sv = Blurred(np.ones(2))
    sv.reset(_fleet(np.random.default_rng(0), 2), 0.0)
    assert sv.truth_tracks(0.0) is None


def test_ideal_surveillance_truth_tracks_before_reset_raises() -> None:
    with pytest.raises(RuntimeError):
        IdealSurveillance(np.ones(2)).truth_tracks(0.0)


@pytest.mark.parametrize("shape", [(), (1,), (4,), (5, 3), (64, 63)])
def test_forward_unit_vector_equals_the_stacked_formula(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(shape))
    el, az = rng.normal(size=shape), rng.normal(size=shape) * 3.0
    ce = np.cos(el)
    expected = np.stack([np.cos(az) * ce, np.sin(az) * ce, -np.sin(el)], axis=-1)
    got = forward_unit_vector(el, az)
    assert got.shape == expected.shape and np.array_equal(got, expected)
    assert got.flags.c_contiguous


def test_forward_unit_vector_keeps_scalar_azimuth_broadcasting() -> None:
    el = np.array([0.1, 0.2, 0.3])
    got = forward_unit_vector(el, 0.5)
    expected = np.stack([np.cos(0.5) * np.cos(el), np.sin(0.5) * np.cos(el), -np.sin(el)], -1)
    assert np.array_equal(got, expected)


def test_capture_check_and_hold_equal_the_plain_formulas() -> None:
    rng = np.random.default_rng(7)
    n = 6
    state = _fleet(rng, n)
    goal = state.position_m + rng.normal(size=(n, 3)) * 3.0
    goal_att = rng.normal(size=(n, 2))
    rule = CaptureRule(np.full(n, 4.0), 0.8, "leave", (2.0, 1.5, 0.5))
    distance = np.linalg.norm(state.position_m - goal, axis=1)
    heading = np.abs(wrap_angle(state.orientation_rad[:, AZIMUTH] - goal_att[:, 1]))
    expected = (distance <= rule.radius_m) & (heading <= rule.heading_tol_rad)
    assert np.array_equal(rule.captured(state, goal, goal_att), expected)
    u, omega = hold_goal_commands(state, goal_att, _envelope(n), rule)
    o = state.orientation_rad
    expected_omega = np.stack(
        [
            -2.0 * wrap_angle(o[:, 0]),
            -1.5 * (o[:, 1] - goal_att[:, 0]),
            -0.5 * wrap_angle(o[:, 2] - goal_att[:, 1]),
        ],
        axis=1,
    )
    assert np.array_equal(omega, expected_omega)
    assert np.array_equal(u, np.full(n, 50.0))


def _reference_kinematic_step(state: FleetState, u_cmd: np.ndarray, w_cmd: np.ndarray, dt: float):
    """KinematicModel._advance as first written: three J evaluations, one per node."""
    u = np.where(state.active, u_cmd, 0.0)
    omega = np.where(state.active[:, None], w_cmd, 0.0)
    a0 = state.orientation_rad
    am = a0 + 0.5 * dt * omega
    a1 = a0 + dt * omega
    j0 = forward_unit_vector(a0[:, 1], a0[:, 2])
    jm = forward_unit_vector(am[:, 1], am[:, 2])
    j1 = forward_unit_vector(a1[:, 1], a1[:, 2])
    position = state.position_m + (dt / 6.0) * u[:, None] * (j0 + 4.0 * jm + j1)
    orientation = a1.copy()
    orientation[:, 2] = wrap_angle(orientation[:, 2])
    orientation[:, 0] = wrap_angle(orientation[:, 0])
    return position, orientation, u


@pytest.mark.parametrize("n", [1, 4, 33])
def test_kinematic_step_equals_the_three_node_formula(n: int) -> None:
    rng = np.random.default_rng(100 + n)
    model = KinematicModel(n)
    state = model.reset(_fleet(rng, n, inactive=(0,) if n > 1 else ()))
    for _ in range(50):
        u, w = rng.uniform(-2.0, 60.0, size=n), rng.normal(size=(n, 3))
        position, orientation, speed = _reference_kinematic_step(state, u, w, 0.01)
        state = model.step(Commands(u, w), 0.01)
        assert np.array_equal(state.position_m, position)
        assert np.array_equal(state.orientation_rad, orientation)
        assert np.array_equal(state.speed_mps, speed)
