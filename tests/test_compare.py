"""``atm-dnf compare``: both models, the open-loop replay, tracking.csv and figures."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.tracking import OPEN_LOOP_COLUMNS, TRACKING_COLUMNS
from atm_dnf.cli.main import main
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.run.comparison import (
    ReplayPlanner,
    comparison_scenarios,
    run_kinematic_recorded,
)
from atm_dnf.run.factory import make_envelope
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario

CROSSING = """
schema_version = 1
name = "crossing_c172p_short"
description = "two c172p crossing at 90 deg, 40 s"
[world]
radius_m = 6000.0
origin_alt_m = 1500.0
[simulation]
model = "jsbsim"
speed_policy = "flyable"
duration_s = 40.0
physics_hz = 120
planner_hz = 10
autopilot_hz = 30
log_hz = 10
[planner]
k = 4.0
[[agents]]
id = "A"
radius_m = 150.0
position_m = [-2500.0, 0.0, 0.0]
goal_m = [2500.0, 0.0, 0.0]
aircraft = "c172p"
[[agents]]
id = "B"
radius_m = 150.0
position_m = [0.0, -2500.0, 20.0]
attitude_deg = [0.0, 0.0, 90.0]
goal_m = [0.0, 2500.0, 20.0]
goal_attitude_deg = [0.0, 90.0]
aircraft = "c172p"
"""

OPEN_LOOP_DRIFT_MAX_M = 150.0  # [m] in 40 s: the autopilot's tracking error alone
DEVIATION_MAX_M = 400.0  # [m] closed loop (replanning on 6-DOF states)


@pytest.fixture()
def crossing(tmp_path: Path) -> Path:
    path = tmp_path / "crossing.toml"
    path.write_text(CROSSING)
    return path


def test_replaying_a_kinematic_run_into_the_kinematic_model_reproduces_it(crossing: Path) -> None:
    """The replay is exact: the recorded commands flown again give the same path."""
    kin, _ = comparison_scenarios(load_scenario(crossing))
    original, recorder = run_kinematic_recorded(kin)
    assert np.isnan(original.captured_at_s).all()  # no capture inside 40 s
    every = kin.simulation.physics_hz // kin.simulation.planner_hz
    sim = Simulation(
        kin,
        flight_model=KinematicModel(kin.n_agents, make_envelope(kin)),
        planner=ReplayPlanner(recorder.record, every),
    )
    sim.capture = None
    replay = sim.run()
    np.testing.assert_array_equal(replay.position_m, original.position_m)
    np.testing.assert_array_equal(replay.u_mps, original.u_mps)


@pytest.mark.slow
def test_compare_writes_both_runs_tracking_and_figures(crossing: Path, tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", str(crossing), "--out", str(out), "--open-loop"]) == 0
    for name in ("kinematic", "jsbsim", "jsbsim_open_loop"):
        assert (out / name / "manifest.json").is_file(), name
        assert (out / name / "plots" / "trajectories.png").is_file(), name
    for name in ("compare_trajectories.png", "compare_deviation.png"):
        assert (out / "plots" / name).is_file()
    table = pd.read_csv(out / "tracking.csv")
    assert list(table.columns) == TRACKING_COLUMNS + OPEN_LOOP_COLUMNS
    assert list(table["agent"]) == ["A", "B"]
    numeric = table.drop(columns=["agent", "arrival_time_kinematic_s", "arrival_time_jsbsim_s"])
    assert np.isfinite(numeric.to_numpy(dtype=float)).all()
    assert (table["max_deviation_m"] < DEVIATION_MAX_M).all()
    assert (table["open_loop_max_drift_m"] < OPEN_LOOP_DRIFT_MAX_M).all()
    assert (table["speed_tracking_rms_mps"] < 1.0).all()
    assert (np.degrees(table["elevation_tracking_rms_rad"]) < 0.5).all()
    # The kinematic run's states carry no autopilot columns, the JSBSim run's do.
    kin_states = pd.read_csv(out / "kinematic" / "states.csv")
    jsb_states = pd.read_csv(out / "jsbsim" / "states.csv")
    assert "ref_azimuth_rad" not in kin_states and "ref_azimuth_rad" in jsb_states


def test_compare_refuses_a_scenario_without_aircraft(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "no_aircraft.toml"
    path.write_text(CROSSING.replace('aircraft = "c172p"\n', ""))
    assert main(["compare", str(path), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "agents[0].aircraft" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_open_loop_replay_runs_to_the_kinematic_duration(crossing: Path) -> None:
    from atm_dnf.run.comparison import run_open_loop

    kin, jsb = comparison_scenarios(load_scenario(crossing))
    jsb = dataclasses.replace(jsb, simulation=dataclasses.replace(jsb.simulation, duration_s=10.0))
    kin = dataclasses.replace(kin, simulation=dataclasses.replace(kin.simulation, duration_s=10.0))
    original, recorder = run_kinematic_recorded(kin)
    replay = run_open_loop(jsb, recorder.record, float(original.t_s[-1]))
    assert replay.status == "ok"
    np.testing.assert_allclose(replay.u_mps, original.u_mps)  # the same commands were flown
    drift = np.linalg.norm(replay.position_m - original.position_m, axis=2)
    assert drift.max() < 30.0  # [m] in 10 s
