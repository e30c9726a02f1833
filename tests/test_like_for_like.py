"""Like for like: every resolver of pairwise_airliners flies the identical aircraft."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from atm_dnf.batch.like_for_like import flight_setup, like_for_like
from atm_dnf.batch.study import load_study
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import write_run_folder
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario

ENCOUNTERS = 2  # of the study's 300
SHORT_S = 30.0  # [s] flown of each run (the envelope is what is checked, not the outcome)


@pytest.fixture(scope="module")
def airliner_runs():
    study = load_study(scenarios_dir() / "studies" / "pairwise_airliners.toml")
    runs = [r for r in study.runs if r.labels["index"] < ENCOUNTERS]
    assert len(runs) == 3 * ENCOUNTERS
    return study, runs


def test_every_resolver_flew_the_identical_envelope(airliner_runs, tmp_path: Path) -> None:
    _, runs = airliner_runs
    setups: dict[int, dict[str, str]] = {}
    for spec in runs:
        sim = dataclasses.replace(spec.scenario.simulation, duration_s=SHORT_S)
        result = Simulation(dataclasses.replace(spec.scenario, simulation=sim)).run()
        folder = write_run_folder(result, tmp_path / spec.run_id)
        manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
        assert manifest["model"] == "kinematic" and manifest["speed_policy"] == "flyable"
        setup = flight_setup(load_scenario(folder / "scenario.toml"))
        resolver = manifest["scenario"]["planner"]["resolver"]
        setups.setdefault(spec.labels["index"], {})[resolver] = json.dumps(setup, sort_keys=True)
    for by_resolver in setups.values():
        assert set(by_resolver) == {"dnf", "mvp", "none"}
        assert len(set(by_resolver.values())) == 1, by_resolver


def test_the_study_plan_says_nothing_differs(airliner_runs) -> None:
    study, _ = airliner_runs
    report = like_for_like(study.runs)
    assert report["differ"] == {} and not report["paper_mode"]
    assert report["encounters"] == 300 and report["resolvers"] == ["dnf", "mvp", "none"]


def test_a_difference_between_resolvers_is_named(airliner_runs) -> None:
    _, runs = airliner_runs
    first = [r for r in runs if r.labels["index"] == 0]
    changed = []
    for r in first:
        sc = r.scenario
        if sc.planner.resolver == "mvp":
            sim = dataclasses.replace(sc.simulation, duration_s=sc.simulation.duration_s / 2)
            sc = dataclasses.replace(sc, simulation=sim)
        changed.append(SimpleNamespace(scenario=sc, labels=r.labels))
    report = like_for_like(changed)
    assert list(report["differ"]) == ["duration_s"]
    assert report["differ"]["duration_s"]["encounters"] == 1
