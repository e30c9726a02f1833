"""Study files: expansion into runs, deterministic ids, overrides, refusal of bad studies."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from atm_dnf.batch import load_study, run_id
from atm_dnf.batch.overrides import apply_overrides, key_problem
from atm_dnf.cli.main import main
from atm_dnf.errors import InputError
from atm_dnf.generators import generate
from atm_dnf.paths import scenarios_dir

STUDIES = scenarios_dir() / "studies"


def test_shipped_studies_expand_to_their_runs() -> None:
    ci = load_study(STUDIES / "ci_conflicts.toml")
    assert len(ci.runs) == (2 + 2 + 1 + 3) * 3
    assert ci.grid_keys == ("planner.resolver",)
    assert {r.labels["planner.resolver"] for r in ci.runs} == {"dnf", "none", "mvp"}
    assert all(r.scenario.simulation.physics_hz == 100 for r in ci.runs)
    big = load_study(STUDIES / "pairwise_random.toml")
    assert len(big.runs) == 600
    assert {r.scenario.simulation.model for r in big.runs} == {"kinematic"}
    encounters = {r.labels["encounter"] for r in big.runs}
    assert len(encounters) == 200
    ids = [r.run_id for r in big.runs]
    assert len(set(ids)) == len(ids)


def test_run_ids_are_deterministic_and_follow_the_parameters() -> None:
    a = load_study(STUDIES / "ci_conflicts.toml")
    b = load_study(STUDIES / "ci_conflicts.toml")
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]
    s = a.runs[0].scenario
    assert run_id(s) == a.runs[0].run_id
    changed = apply_overrides(s, {"planner.k": 4.0}, "test")
    assert run_id(changed) != run_id(s)
    assert run_id(apply_overrides(s, {"planner.k": s.planner.k}, "test")) == run_id(s)


def test_overrides_reach_every_kind_of_key() -> None:
    s = generate("crossing", 1, 0, {})[0].scenario
    out = apply_overrides(
        s,
        {
            "agents.radius_m": 0.04,
            "agents[1].speed_mps": 0.3,
            "agents[0].attitude_deg": [0.0, 0.0, 90.0],
            "surveillance.kind": "mavlink",
            "surveillance.burst.p_good_to_bad": 0.1,
            "simulation.seed": 7,
        },
        "test",
    )
    assert [a.radius_m for a in out.agents] == [0.04, 0.04]
    assert out.agents[1].speed_mps == 0.3
    assert out.agents[0].attitude_rad[2] == pytest.approx(math.pi / 2, abs=1e-15)
    assert out.surveillance.burst is not None and out.surveillance.burst.p_good_to_bad == 0.1
    assert out.simulation.seed == 7
    assert key_problem("planner.kk") is not None
    assert key_problem("agents[3].goal_m") is None
    assert key_problem("weather.wind_mps") is not None


BAD_STUDY = """\
schema_version = 1
name = "bad"

[[scenarios]]
file = "no_such_scenario.toml"

[[generators]]
kind = "spiral"

[[generators]]
kind = "crossing"
count = 0

[[generators]]
kind = "random_pairwise"
params = { t_cpa_s = [2.0, 1.0] }

[runs]
models = ["kinematic", "helicopter"]

[grid]
"planner.kk" = [1.0, 2.0]
"surveillance.latency_s" = 0.5
"""

BAD_VALUE_STUDY = """\
name = "bad_value"

[[generators]]
kind = "head_on"

[grid]
"planner.k" = [2.0, -1.0]
"""


def test_a_bad_study_is_refused_before_any_run(tmp_path: Path, capsys) -> None:
    study = tmp_path / "bad.toml"
    study.write_text(BAD_STUDY, encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_study(study)
    lines = err.value.problems
    expected = [
        "scenarios[0].file: expected an existing scenario file",
        "generators[0].kind: expected one of",
        "generators[1].count: expected an integer >= 1",
        "generators[2].params.t_cpa_s: expected [lo, hi] with lo <= hi",
        "runs.models: expected a non-empty array",
        'grid."planner.kk": expected a key of [planner]',
        'grid."surveillance.latency_s": expected a non-empty array of values',
    ]
    for fragment in expected:
        assert sum(fragment in line for line in lines) == 1, (fragment, lines)
    assert len(lines) == len(expected)
    assert all(line.startswith(str(study)) for line in lines)
    # the command line: exit 2, one line per problem on stderr, nothing written
    out = tmp_path / "batch"
    assert main(["batch", str(study), "--out", str(out)]) == 2
    stderr = capsys.readouterr().err.strip().splitlines()
    assert stderr == lines
    assert not out.exists()


def test_a_bad_grid_value_is_named_once(tmp_path: Path) -> None:
    study = tmp_path / "bad_value.toml"
    study.write_text(BAD_VALUE_STUDY, encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_study(study)
    assert err.value.problems == [
        f'{study}: grid."planner.k": expected a positive number, got -1.0'
    ]


def test_run_ids_stay_those_of_earlier_versions() -> None:
    """A batch folder written before the tomli-w writer still resumes: same TOML, same ids.

    The ids below were computed with the hand-written writer this one replaced.
    """
    runs = load_study(STUDIES / "ci_conflicts.toml").runs
    assert [r.run_id for r in runs[:3]] == [
        "2d54c51466ed5666",
        "146a96c3a5af385c",
        "d3375ff1064760cc",
    ]
