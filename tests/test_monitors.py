"""Monitors of the theory's assumptions: livelock on constructed tracks, the seed scenario."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import write_run_folder
from atm_dnf.run.monitors import (
    agent_monitors,
    livelock_start,
    planner_trace,
    reached_goal,
    run_monitors,
)
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.scenario.loader import load_scenario

# one xdist worker for the module (with --dist loadgroup): the seed run is flown once
pytestmark = pytest.mark.xdist_group("seed_monitors")

README_TOL = 1e-9  # the README's stated fractions are exact ratios of planner steps
CIRCLE_RADIUS_M = 10_000.0
SPEED_MPS = 230.0


def _circling(duration_s: float = 1875.0, centre_m: float = 35_000.0) -> tuple[np.ndarray, ...]:
    """An airliner flying 10 km circles 35 km from its goal (the origin), logged at 1 Hz."""
    t = np.arange(0.0, duration_s + 0.5, 1.0)
    angle = SPEED_MPS * t / CIRCLE_RADIUS_M
    pos = np.stack(
        [centre_m + CIRCLE_RADIUS_M * np.cos(angle), CIRCLE_RADIUS_M * np.sin(angle), 0 * t],
        axis=1,
    )
    return t, pos


def test_livelock_flags_a_circling_aircraft_from_its_first_loop() -> None:
    t, pos = _circling()
    start = livelock_start(t, pos, np.zeros(3), reached_goal=False, closing_m=4630.0)
    assert start == pytest.approx(0.0, abs=1.0)  # [s] one log period


def test_livelock_ignores_straight_flight_one_loop_and_reached_goals() -> None:
    t = np.arange(0.0, 600.0)
    straight = np.stack([SPEED_MPS * t, 0 * t, 0 * t], axis=1)
    goal = np.array([1e6, 0.0, 0.0])
    assert math.isnan(livelock_start(t, straight, goal, False, 4630.0))
    t_c, circle = _circling()
    assert math.isnan(livelock_start(t_c, circle, np.zeros(3), True, 4630.0))
    # one full turn (a 360 to resolve a conflict), then straight on: not a livelock
    _, one = _circling(duration_s=2 * math.pi * CIRCLE_RADIUS_M / SPEED_MPS + 5.0)
    tail = one[-1] + np.outer(np.arange(1, 400), [0.0, SPEED_MPS, 0.0])
    track = np.vstack([one, tail])
    times = np.arange(len(track), dtype=float)
    assert math.isnan(livelock_start(times, track, np.array([0.0, 1e6, 0.0]), False, 4630.0))


def test_livelock_ignores_a_spiral_that_closes_on_the_goal() -> None:
    t = np.arange(0.0, 3000.0)
    radius = 40_000.0 * (1.0 - t / 3000.0) + 5_000.0  # closes 1.8-7 km per loop
    angle = np.cumsum(SPEED_MPS / radius)
    spiral = np.stack([radius * np.cos(angle), radius * np.sin(angle), 0 * t], axis=1)
    assert math.isnan(livelock_start(t, spiral, np.zeros(3), False, 1000.0))


@pytest.fixture(scope="module")
def seed_run() -> RunResult:
    return Simulation(load_scenario(scenarios_dir() / "seed_4agents.toml")).run()


@pytest.mark.slow
def test_seed_scenario_monitors_reproduce_the_readme(seed_run: RunResult) -> None:
    agents = agent_monitors(seed_run, reached_goal(seed_run))
    m = run_monitors(seed_run, agents)
    # README, "What the DNF does": 20,000 planner steps of 1 ms
    assert m["planner_steps"] == 20_000
    assert m["guard_step_fraction"] == pytest.approx(0.0336, abs=README_TOL)
    assert m["crossing_window_fraction"] == pytest.approx(0.5752, abs=README_TOL)
    assert m["lyapunov_covered_fraction"] == pytest.approx(0.3912, abs=README_TOL)
    assert m["approach_start_s"] == pytest.approx(0.696, abs=README_TOL)
    assert m["approach_end_s"] == pytest.approx(7.859, abs=README_TOL)
    assert m["approach_fraction"] == pytest.approx(0.35815, abs=README_TOL)
    assert m["goal_plane_crossings"] == 13_775
    assert m["v_increasing_steps_covered"] == 0  # V never rises where the argument applies
    assert m["v_final"] > m["v_at_approach_end"]  # ... and rises overall after the approach
    assert m["livelocked_agents"] == 0 and m["agents_left_workspace"] == 0
    assert not agents["livelock"].any()


@pytest.mark.slow
def test_seed_scenario_guard_events_are_episodes_at_their_first_step(
    seed_run: RunResult, tmp_path
) -> None:
    folder = write_run_folder(seed_run, tmp_path / "run")
    events = pd.read_csv(folder / "events.csv")
    guard = events[events["kind"] == "speed_guard"]
    trace = planner_trace(seed_run)
    assert trace is not None
    first_guard_s = trace.t_s[np.flatnonzero(trace.guard_any)[0]]
    assert guard["t_s"].min() == pytest.approx(first_guard_s, abs=1e-12)
    assert guard["t_s"].max() < 0.7  # [s] every episode starts in the initial conflict
    assert len(guard) < 30  # episodes, not one event per guard tick (782 ticks)
    monitors = pd.read_csv(folder / "monitors.csv")
    assert monitors["guard_step_fraction"].iloc[0] == pytest.approx(0.0336, abs=README_TOL)
    summary = pd.read_csv(folder / "summary.csv")
    assert summary["goal_plane_crossings"].sum() == 13_775
    assert not summary["livelock"].any()


def test_monitors_figure_from_the_run_folder(tmp_path) -> None:
    from analysis.monitor_plots import monitor_series, plot_monitors
    from atm_dnf.run.reader import read_run_folder

    sc = load_scenario(scenarios_dir() / "headon_2agents.toml")
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration_s=2.0))
    folder = write_run_folder(Simulation(sc).run(), tmp_path / "run")
    series = monitor_series(read_run_folder(folder))
    assert series["goal_distance_m"].shape == (len(series["t_s"]), 2)
    path = plot_monitors(folder)
    assert path == folder / "plots" / "monitors.png" and path.stat().st_size > 10_000  # [bytes]
