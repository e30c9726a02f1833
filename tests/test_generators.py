"""Encounter generators: geometry as designed, files valid, seeds reproducible, errors clear."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import tomllib

from atm_dnf.errors import InputError
from atm_dnf.generators import GENERATORS, generate
from atm_dnf.scenario.loader import load_scenario, parse_scenario, scenario_to_toml
from atm_dnf.scenario.model import Scenario

GEOM_TOL = 1e-9  # [world radii] geometry of the straight legs
KINDS = sorted(GENERATORS)


def _legs(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start positions, velocities and goals of every agent, shapes (N, 3)."""
    start = np.array([a.position_m for a in s.agents])
    goal = np.array([a.goal_m for a in s.agents])
    el = np.array([a.attitude_rad[1] for a in s.agents])
    az = np.array([a.attitude_rad[2] for a in s.agents])
    speed = np.array([a.speed_mps for a in s.agents])
    v = speed[:, None] * np.stack(
        [np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), -np.sin(el)], axis=1
    )
    return start, v, goal


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("scale", ["paper", "metres"])
def test_every_kind_writes_valid_scenarios_that_fit(kind: str, scale: str) -> None:
    params = {}
    if scale == "metres":
        params = {"world_radius_m": 20000.0, "speed_mps": 50.0, "radius_m": 500.0}
    encounters = generate(kind, 4, 3, params)
    for enc in encounters:
        s = enc.scenario
        # exact round trip through the loader: the file is an ordinary scenario
        assert parse_scenario(tomllib.loads(scenario_to_toml(s))) == s
        start, v, goal = _legs(s)
        usable = 0.9 * s.world.radius_m - s.agents[0].radius_m
        assert np.all(np.linalg.norm(start, axis=1) <= usable * (1 + 1e-9))
        assert np.all(np.linalg.norm(goal, axis=1) <= usable * (1 + 1e-9))
        for pts in (start, goal):
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e300
            assert d.min() >= 2.0 * 2.0 * s.agents[0].radius_m * (1 - 1e-9)
        # each aircraft starts on the straight line to its goal (behind it)
        direction = (goal - start) / np.linalg.norm(goal - start, axis=1, keepdims=True)
        unit_v = v / np.linalg.norm(v, axis=1, keepdims=True)
        assert np.max(np.abs(direction - unit_v)) <= GEOM_TOL


@pytest.mark.parametrize("kind", ["head_on", "crossing", "overtaking", "vertical"])
def test_fixed_pairs_meet_as_designed(kind: str) -> None:
    miss_h, miss_v = 0.03, -0.02
    enc = generate(kind, 1, 5, {"miss_horizontal_m": miss_h, "miss_vertical_m": miss_v})[0]
    start, v, _ = _legs(enc.scenario)
    t = enc.geometry["t_cpa_s"]
    at_cpa = start + v * t
    rel = at_cpa[1] - at_cpa[0]
    assert math.hypot(rel[0], rel[1]) == pytest.approx(abs(miss_h), abs=GEOM_TOL)
    assert -rel[2] == pytest.approx(miss_v, abs=GEOM_TOL)  # intruder above when positive
    # the horizontal relative position at the CPA is perpendicular to the relative velocity
    vrel = v[1] - v[0]
    assert abs(np.dot(rel[:2], vrel[:2])) <= GEOM_TOL * np.linalg.norm(vrel)
    angle = {"head_on": 180.0, "crossing": 90.0, "overtaking": 0.0, "vertical": 90.0}[kind]
    track = np.degrees(np.arctan2(v[:, 1], v[:, 0]))
    assert (track[1] - track[0] - angle + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
    if kind == "overtaking":
        assert np.linalg.norm(v[1]) == pytest.approx(0.5 * np.linalg.norm(v[0]), rel=1e-12)
    if kind == "vertical":
        assert -v[1, 2] == pytest.approx(0.2 * 0.5, rel=1e-12)  # climbs at 0.2 x nominal speed
        assert v[0, 2] == 0.0


def test_random_pairwise_draws_inside_its_ranges() -> None:
    ranges = {
        "relative_bearing_deg": [30.0, 150.0],
        "closing_speed_mps": [0.4, 0.8],
        "horizontal_speed_mps": [0.4, 0.6],
        "vertical_rate_mps": [-0.05, 0.05],
        "t_cpa_s": [1.0, 1.4],
        "miss_horizontal_m": [0.0, 0.1],
        "miss_vertical_m": [-0.05, 0.05],
    }
    for enc in generate("random_pairwise", 40, 9, ranges):
        g = enc.geometry
        assert 30.0 <= abs(g["relative_bearing_deg"]) <= 150.0
        assert 0.4 <= g["closing_speed_mps"] <= 0.8
        assert 1.0 <= g["t_cpa_s"] <= 1.4
        assert 0.0 <= abs(g["miss_horizontal_m"]) <= 0.1
        start, v, _ = _legs(enc.scenario)
        assert np.linalg.norm((v[1] - v[0])[:2]) == pytest.approx(g["closing_speed_mps"], rel=1e-9)
        for k in range(2):
            assert 0.4 - 1e-12 <= np.linalg.norm(v[k, :2]) <= 0.6 + 1e-12
            assert -0.05 - 1e-12 <= -v[k, 2] <= 0.05 + 1e-12
        rel = (start[1] + v[1] * g["t_cpa_s"]) - (start[0] + v[0] * g["t_cpa_s"])
        assert math.hypot(rel[0], rel[1]) == pytest.approx(abs(g["miss_horizontal_m"]), abs=1e-9)


def test_seeded_and_independent_of_count() -> None:
    a = generate("random_pairwise", 5, 42, {})
    b = generate("random_pairwise", 2, 42, {})
    c = generate("random_pairwise", 2, 43, {})
    assert [e.scenario for e in a[:2]] == [e.scenario for e in b]
    assert a[0].scenario.agents != c[0].scenario.agents


def test_ring_and_sphere_goals_are_near_antipodal() -> None:
    for kind in ("ring", "sphere"):
        enc = generate(kind, 1, 1, {"n_aircraft": 8, "goal_jitter_deg": 5.0})[0]
        start, _, goal = _legs(enc.scenario)
        cos = np.sum(start * -goal, axis=1) / (
            np.linalg.norm(start, axis=1) * np.linalg.norm(goal, axis=1)
        )
        assert np.all(np.degrees(np.arccos(np.clip(cos, -1, 1))) <= 5.0 + 1e-9)
        if kind == "ring":
            assert np.all(start[:, 2] == 0.0)


def test_converging_flows_share_the_centre() -> None:
    enc = generate("converging_flows", 1, 2, {"n_flows": 3, "per_flow": 2})[0]
    start, v, _ = _legs(enc.scenario)
    # every track passes through the workspace centre
    cross = np.cross(start, v)
    assert np.max(np.linalg.norm(cross, axis=1)) <= GEOM_TOL


@pytest.mark.parametrize(
    ("kind", "params", "fragment"),
    [
        ("spiral", {}, "kind: expected one of"),
        ("crossing", {"angel_deg": 45}, "angel_deg: expected one of"),
        ("crossing", {"angle_deg": "wide"}, "angle_deg: expected a finite number"),
        ("crossing", {"t_cpa_s": 100.0}, "t_cpa_s: expected at most"),
        ("random_pairwise", {"t_cpa_s": [2.0, 1.0]}, "t_cpa_s: expected [lo, hi] with lo <= hi"),
        ("ring", {"n_aircraft": 200}, "starts are"),
        ("crossing", {"speed_policy": "flyable"}, "aircraft: expected a profile name"),
        ("crossing", {"aircraft": "no_such_plane"}, "aircraft: expected a valid aircraft profile"),
        ("crossing", {"margin": 1.0}, "margin: expected a finite number >= 0 and < 1, got 1.0"),
        ("ring", {"n_aircraft": 1}, "n_aircraft: expected an integer >= 2, got 1"),
        ("converging_flows", {"spread_deg": 400.0}, "spread_deg: expected a finite number > 0"),
        ("random_pairwise", {"closing_speed_mps": [0.0, 1.0]}, "closing_speed_mps: expected 2"),
    ],
)
def test_bad_parameters_are_input_errors(kind: str, params: dict, fragment: str) -> None:
    with pytest.raises(InputError) as err:
        generate(kind, 1, 0, params)
    assert len(err.value.problems) == 1
    assert fragment in err.value.problems[0]
    assert err.value.problems[0].startswith("atm-dnf generate: ")


def test_cli_writes_files_and_index(tmp_path: Path) -> None:
    from atm_dnf.cli.main import main

    out = tmp_path / "gen"
    code = main(
        [
            "generate",
            "random_pairwise",
            "--out",
            str(out),
            "--count",
            "3",
            "--seed",
            "4",
            "t_cpa_s=[1.0, 1.2]",
        ]
    )
    assert code == 0
    files = sorted(out.glob("*.toml"))
    assert len(files) == 3
    rows = list(csv.DictReader((out / "encounters.csv").open()))
    assert [r["file"] for r in rows] == [f.name for f in files]
    for f, row in zip(files, rows, strict=True):
        s = load_scenario(f)
        assert 1.0 <= float(row["t_cpa_s"]) <= 1.2
        assert s.n_agents == 2
    assert main(["generate", "crossing", "--out", str(out), "angle_deg=wide"]) == 2
