"""The files a study needs: separation.csv, geodetic positions in states.csv, ``atm-dnf plot``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from atm_dnf.cli.main import main
from atm_dnf.generators import generate
from atm_dnf.geodesy import LocalFrame
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.execute import execute_run
from atm_dnf.run.folder import (
    SEPARATION_ALL_PAIRS_MAX_AGENTS,
    SEPARATION_COLUMNS,
    SEPARATION_NEAR_CLEARANCES,
    separation_frame,
)
from atm_dnf.run.reader import read_run_folder
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.run.summary import pair_distances
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario

GEODETIC_ROUND_TRIP_M = 1e-6  # [m] lat/lon/alt back to NED: the tested geodesy inverse
SEED_DURATION_S = 2.0  # [s] of the seed scenario: the initial conflict


def _short(path: Path, duration_s: float) -> Scenario:
    sc = load_scenario(path)
    return dataclasses.replace(
        sc, simulation=dataclasses.replace(sc.simulation, duration_s=duration_s)
    )


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """seed_4agents (4 agents, 6 pairs) for its initial conflict, without figures."""
    sc = _short(scenarios_dir() / "seed_4agents.toml", SEED_DURATION_S)
    out = tmp_path_factory.mktemp("seed") / "run"
    assert execute_run(sc, out, plots=False).status == "ok"
    return out


def test_separation_minimum_per_pair_is_pairs_minimum(seed_run: Path) -> None:
    sep = pd.read_csv(seed_run / "separation.csv", dtype={"agent_a": str, "agent_b": str})
    pairs = pd.read_csv(seed_run / "pairs.csv", dtype={"agent_a": str, "agent_b": str})
    assert list(sep.columns) == SEPARATION_COLUMNS
    states = pd.read_csv(seed_run / "states.csv")
    n_samples = states["t_s"].nunique()
    assert len(sep) == n_samples * len(pairs)  # every pair at every sample (all active)
    grouped = sep.groupby(["agent_a", "agent_b"])
    minimum = grouped["distance_m"].min()
    at = sep.loc[grouped["distance_m"].idxmin()].set_index(["agent_a", "agent_b"])["t_s"]
    for row in pairs.itertuples():
        key = (row.agent_a, row.agent_b)
        assert minimum[key] == row.min_separation_m  # exactly: same samples, same arithmetic
        assert at[key] == row.time_of_min_s
        assert grouped["distance_over_clearance"].min()[key] == pytest.approx(
            row.min_separation_m / row.clearance_m, rel=1e-15
        )
    summary = pd.read_csv(seed_run / "summary.csv")
    assert summary["min_separation_m"].min() == pairs["min_separation_m"].min()


def test_states_carry_geodetic_positions_that_map_back(seed_run: Path) -> None:
    run = read_run_folder(seed_run)
    world = run.scenario_table()["world"]
    frame = LocalFrame(world["origin_lat_deg"], world["origin_lon_deg"], world["origin_alt_m"])
    s = run.states
    ned = frame.geodetic_to_ned(s["lat_deg"], s["lon_deg"], s["alt_m"])
    back = np.abs(ned - s[["x_m", "y_m", "z_m"]].to_numpy())
    assert back.max() < GEODETIC_ROUND_TRIP_M
    np.testing.assert_allclose(s["alt_m"], world["origin_alt_m"] - s["z_m"], rtol=0, atol=1e-9)


def test_a_large_fleet_keeps_only_the_pairs_that_came_near(tmp_path: Path) -> None:
    """Beyond the all-pairs limit, separation.csv keeps pairs within 10 clearances."""
    n = SEPARATION_ALL_PAIRS_MAX_AGENTS + 4
    (encounter,) = generate("sphere", 1, 3, {"n_aircraft": n})
    sc = dataclasses.replace(
        encounter.scenario,
        simulation=dataclasses.replace(
            encounter.scenario.simulation, duration_s=0.2, physics_hz=100, planner_hz=100,
            log_hz=50,
        ),
    )  # fmt: skip
    out = tmp_path / "run"
    execute_run(sc, out, plots=False)
    sep = pd.read_csv(out / "separation.csv", dtype={"agent_a": str, "agent_b": str})
    pairs = pd.read_csv(out / "pairs.csv", dtype={"agent_a": str, "agent_b": str})
    near = pairs[pairs["min_separation_m"] <= SEPARATION_NEAR_CLEARANCES * pairs["clearance_m"]]
    kept = set(zip(sep["agent_a"], sep["agent_b"], strict=True))
    assert kept == set(zip(near["agent_a"], near["agent_b"], strict=True))
    assert 0 < len(near) < len(pairs)  # the rule really dropped pairs here
    minimum = sep.groupby(["agent_a", "agent_b"])["distance_m"].min()
    for row in near.itertuples():
        assert minimum[(row.agent_a, row.agent_b)] == row.min_separation_m


def _all_pairs_separation(result: RunResult) -> pd.DataFrame:
    """separation.csv as every pair's distances filtered by each pair's minimum (the
    all-pairs rule the folder writer follows without the all-pairs tables)."""
    pairs, dist = pair_distances(result.position_m)
    radius = np.array([a.radius_m for a in result.scenario.agents])
    clearance = radius[pairs[:, 0]] + radius[pairs[:, 1]]
    both = result.active[:, pairs[:, 0]] & result.active[:, pairs[:, 1]]
    nearest = np.where(both, dist, np.inf).min(axis=0)
    k, p = np.nonzero(both & (nearest <= SEPARATION_NEAR_CLEARANCES * clearance)[None, :])
    ids = np.array(result.agent_ids, dtype=object)
    return pd.DataFrame(
        {
            "t_s": result.t_s[k],
            "agent_a": ids[pairs[p, 0]],
            "agent_b": ids[pairs[p, 1]],
            "distance_m": dist[k, p],
            "distance_over_clearance": dist[k, p] / clearance[p],
        }
    )


@pytest.mark.parametrize("spread", [1.0, 1e4])
def test_separation_at_scale_equals_the_all_pairs_rule_bit_for_bit(spread: float) -> None:
    """80 aircraft: the near pairs from a k-d tree per sample give the all-pairs rows exactly
    (spread 1e4: the aircraft moved 10,000 x apart, so that no pair comes near)."""
    (encounter,) = generate("sphere", 1, 5, {"n_aircraft": 80})
    sc = encounter.scenario
    sim = dataclasses.replace(
        sc.simulation, duration_s=0.3, physics_hz=50, planner_hz=50, log_hz=20
    )
    result = Simulation(dataclasses.replace(sc, simulation=sim)).run()
    result = dataclasses.replace(result, position_m=result.position_m * spread)
    expected = _all_pairs_separation(result)
    got = separation_frame(result)
    assert (len(got) > 0) == (spread == 1.0)
    kept = len(set(zip(got["agent_a"], got["agent_b"], strict=True)))
    assert kept < 80 * 79 // 2  # the rule dropped pairs
    pd.testing.assert_frame_equal(
        got.reset_index(drop=True), expected.reset_index(drop=True), check_exact=True,
        check_dtype=False,
    )  # fmt: skip


def _headon_file(tmp_path: Path, duration_s: float = 1.0) -> Path:
    """headon_2agents.toml with a shorter duration."""
    text = (scenarios_dir() / "headon_2agents.toml").read_text()
    path = tmp_path / "h.toml"
    path.write_text(text.replace("duration_s = ", f"duration_s = {duration_s} #", 1))
    return path


def test_plot_redraws_the_figures_of_a_no_plots_run(tmp_path: Path, capsys) -> None:
    scenario = _headon_file(tmp_path)
    drawn, bare = tmp_path / "drawn", tmp_path / "bare"
    assert main(["run", str(scenario), "--out", str(drawn)]) == 0
    assert main(["run", str(scenario), "--out", str(bare), "--no-plots"]) == 0
    assert not (bare / "plots").exists()
    capsys.readouterr()
    assert main(["plot", str(bare)]) == 0
    printed = capsys.readouterr().out.split()
    expected = sorted(p.name for p in (drawn / "plots").glob("*.png"))
    assert sorted(p.name for p in (bare / "plots").glob("*.png")) == expected
    assert sorted(Path(p).name for p in printed) == expected
    for name in expected:  # same data, same figure size
        assert (bare / "plots" / name).stat().st_size > 10_000
    # --out DIR: the same figures elsewhere; DIR holding foreign files is refused
    assert main(["plot", str(bare), "--out", str(tmp_path / "figs")]) == 0
    assert sorted(p.name for p in (tmp_path / "figs").glob("*.png")) == expected
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    assert main(["plot", str(bare), "--out", str(tmp_path / "busy")]) == 2
    assert (tmp_path / "busy" / "notes.txt").read_text() == "mine"


def test_plot_draws_a_batch_folder_and_its_runs(tmp_path: Path, capsys) -> None:
    study = tmp_path / "study.toml"
    study.write_text(
        'schema_version = 1\nname = "two"\n[[scenarios]]\nfile = "h.toml"\n'
        '[grid]\n"planner.resolver" = ["dnf", "none"]\n'
    )
    _headon_file(tmp_path)
    out = tmp_path / "batch"
    assert main(["batch", str(study), "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    assert not (out / "plots").exists()
    assert main(["plot", str(out), "--runs"]) == 0
    assert (out / "plots" / "min_separation.png").is_file()
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2
    for run in runs:
        assert (run / "plots" / "trajectories.png").is_file()


def test_plot_refuses_a_folder_it_cannot_read(tmp_path: Path, capsys) -> None:
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected a run folder" in err


def test_plot_draws_a_comparison_folder(tmp_path: Path, capsys) -> None:
    from tests.test_output_safety import CROSSING_C172P

    scenario = tmp_path / "crossing.toml"
    scenario.write_text(CROSSING_C172P)
    out = tmp_path / "cmp"
    assert main(["compare", str(scenario), "--out", str(out), "--no-plots"]) == 0
    assert not list(out.rglob("*.png"))
    assert main(["plot", str(out)]) == 0
    for name in ("kinematic", "jsbsim"):
        assert (out / name / "plots" / "trajectories.png").is_file()
    drawn = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert drawn == ["compare_deviation.png", "compare_trajectories.png"]
    assert (out / "tracking.csv").is_file()  # the table is not redrawn, only the figures
