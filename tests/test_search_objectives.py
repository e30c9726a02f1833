"""The objectives: time to reach the goal (never reached = the penalty) and the model deviation."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from atm_dnf.batch.job import final_dir
from atm_dnf.run.reader import read_run_folder
from atm_dnf.search.driver import run_search
from atm_dnf.search.evaluate import EVALUATIONS
from atm_dnf.search.objective import NEVER_REACHED_FACTOR, max_model_deviation_m, reach_time_s
from atm_dnf.search.spec import load_search_spec
from tests.search_specs import HEAD_ON, write_spec

BOTH_MODELS = """
schema_version = 1
name = "deviation_test"
[search]
generator = "head_on"
resolvers = ["dnf"]
model = "both"
objective = "model_deviation"
budget = 5
seed = 1
[search.params]
world_radius_m = 3000.0
speed_policy = "flyable"
aircraft = "c172p"
radius_m = 150.0
heading_deg = 0.0
duration_factor = 1.0
[search.box]
miss_horizontal_m = [-300.0, 300.0]
[search.set]
"world.origin_alt_m" = 1500.0   # the c172p profile's reference altitude (trims there)
[search.optimiser]
population = 5
"""


def test_reach_time_is_the_last_arrival_or_the_penalty() -> None:
    summary = pd.DataFrame(
        {"agent": ["A1", "A2"], "reached_goal": [True, True], "reach_time_s": [3.5, 4.25]}
    )
    assert reach_time_s(summary, 10.0) == 4.25
    summary.loc[1, "reached_goal"] = False
    summary.loc[1, "reach_time_s"] = float("nan")
    assert reach_time_s(summary, 10.0) == NEVER_REACHED_FACTOR * 10.0


@pytest.mark.xdist_group("search_objectives")
def test_time_to_goal_is_maximised_and_read_from_each_run(tmp_path: Path) -> None:
    path = write_spec(tmp_path, HEAD_ON, objective="time_to_goal", budget=10, population=5)
    outcome = run_search(load_search_spec(path), tmp_path / "out", jobs=2, figures=False)
    assert [r.status for r in outcome.rows] == ["ok"] * 10
    for row in outcome.rows:
        run = read_run_folder(final_dir(tmp_path / "out" / EVALUATIONS, row.run_ids[0]))
        duration = run.scenario_table()["simulation"]["duration_s"]
        assert row.objective == float(run.summary["reach_time_s"].max())
        assert 0.0 < row.objective < duration  # straight to the goal: every aircraft arrives
        assert row.score == -row.objective  # maximised
    worst = outcome.worst["none"]
    assert worst is not None
    assert worst.objective == max(r.objective for r in outcome.rows)


@pytest.mark.slow
@pytest.mark.xdist_group("search_objectives")
def test_the_model_deviation_runs_both_models_of_each_encounter(tmp_path: Path) -> None:
    spec_path = tmp_path / "both.toml"
    spec_path.write_text(BOTH_MODELS, encoding="utf-8")
    out = tmp_path / "out"
    outcome = run_search(load_search_spec(spec_path), out, jobs=2, figures=False)
    assert [r.status for r in outcome.rows] == ["ok"] * 5
    for row in outcome.rows:
        kin, jsb = (final_dir(out / EVALUATIONS, i) for i in row.run_ids)
        models = [read_run_folder(f).scenario_table()["simulation"]["model"] for f in (kin, jsb)]
        assert models == ["kinematic", "jsbsim"]
        assert row.objective == max_model_deviation_m(kin, jsb)
        assert row.objective > 1.0  # [m]: the 6-DOF aircraft does not fly the kinematic path
    summary = json.loads((out / "search_summary.json").read_text(encoding="utf-8"))
    assert summary["resolvers"]["dnf"]["worst"]["reproduced"] is True
    assert (out / "worst_dnf" / "kinematic").is_dir() and (out / "worst_dnf" / "jsbsim").is_dir()
