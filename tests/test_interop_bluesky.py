"""Exported .scn files loaded by the real BlueSky (bluesky-simulator 1.1.1, headless subprocess).

BlueSky comes from the optional extra ``bluesky``, which ``make test``
installs; these tests fail (they do not skip) when it is missing.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from atm_dnf.geodesy import LocalFrame
from atm_dnf.interop.bluesky_export import scenario_to_scn
from atm_dnf.interop.bluesky_import import import_scn
from atm_dnf.interop.frames import azimuth_rad, true_heading_deg
from atm_dnf.paths import scenarios_dir
from atm_dnf.profiles import load_profile
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario
from tests.test_interop_import import HAND_WRITTEN

PHYSICAL = [
    "headon_c172p",
    "crossing_c172p",
    "headon_737",
    "crossing_737_A320",
    "ring_6_c172p",
    "seed_4agents_c172p",
]
POSITION_TOL_M = 1.0
ALTITUDE_TOL_M = 0.5
HEADING_TOL_DEG = 0.1
SPEED_TOL_MPS = 0.1

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("bluesky")]


def run_bluesky(files: list[Path], workdir: Path, seconds: float = 0.0) -> list[dict[str, Any]]:
    """Load ``files`` in one headless BlueSky subprocess; its JSON reports."""
    argv = [sys.executable, "-m", "atm_dnf.interop.bluesky_load", *map(str, files)]
    argv += ["--workdir", str(workdir), "--seconds", str(seconds)]
    proc = subprocess.run(
        argv,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    reports: list[dict[str, Any]] = json.loads(proc.stdout)
    return reports


@pytest.fixture(scope="module")
def bluesky_workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """BlueSky's working folder, shared so its navigation cache is built once."""
    return tmp_path_factory.mktemp("bluesky_workdir")


@pytest.fixture(scope="module")
def loaded(
    tmp_path_factory: pytest.TempPathFactory, bluesky_workdir: Path
) -> dict[str, tuple[Scenario, dict[str, Any]]]:
    """Every shipped physical-scale scenario exported, and the hand-written file imported.

    One BlueSky subprocess loads all the ``.scn`` files (about 10 s); the
    scenarios they should match are keyed by name (``"hand"``: the import of
    the hand-written file of ``test_interop_import``).
    """
    folder = tmp_path_factory.mktemp("bluesky_export")
    files = []
    scenarios = {}
    for name in PHYSICAL:
        scenario = load_scenario(scenarios_dir() / f"{name}.toml")
        path = folder / f"{name}.scn"
        path.write_text(scenario_to_scn(scenario, name), encoding="utf-8")
        files.append(path)
        scenarios[name] = scenario
    hand = folder / "hand.scn"
    hand.write_text(HAND_WRITTEN, encoding="utf-8")
    files.append(hand)
    scenarios["hand"] = import_scn(hand).scenario
    reports = run_bluesky(files, bluesky_workdir)
    return {name: (scenarios[name], rep) for name, rep in zip(scenarios, reports, strict=True)}


def speed_of(agent: Any) -> float:
    if agent.speed_mps is not None:
        return float(agent.speed_mps)
    return load_profile(agent.aircraft).envelope.cruise_speed_mps


@pytest.mark.parametrize("name", [*PHYSICAL, "hand"])
def test_bluesky_creates_the_same_aircraft(
    loaded: dict[str, tuple[Scenario, dict[str, Any]]], name: str
) -> None:
    scenario, report = loaded[name]  # "hand": BlueSky's reading of the file against the import
    assert not any("rror" in e for e in report["echo"]), report["echo"]
    assert report["simt_s"] == 0.0
    aircraft = {a["id"]: a for a in report["aircraft"]}
    assert len(aircraft) == scenario.n_agents
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    for agent in scenario.agents:
        ac = aircraft[agent.id.upper()]
        ned = frame.geodetic_to_ned(ac["lat_deg"], ac["lon_deg"], ac["alt_m"])
        assert np.linalg.norm(ned - np.array(agent.position_m)) < POSITION_TOL_M
        assert abs(ac["alt_m"] - (w.origin_alt_m - agent.position_m[2])) < ALTITUDE_TOL_M
        # BlueSky's heading is true at the aircraft: compare in both directions of the conversion.
        expected_hdg = true_heading_deg(frame, ac["lat_deg"], ac["lon_deg"], agent.attitude_rad[2])
        assert abs((ac["hdg_deg"] - expected_hdg + 180.0) % 360.0 - 180.0) < HEADING_TOL_DEG
        az = azimuth_rad(frame, ac["lat_deg"], ac["lon_deg"], ac["hdg_deg"])
        diff = (az - agent.attitude_rad[2] + math.pi) % (2 * math.pi) - math.pi
        assert abs(math.degrees(diff)) < HEADING_TOL_DEG
        assert abs(ac["tas_mps"] - speed_of(agent)) < SPEED_TOL_MPS


@pytest.mark.parametrize("name", PHYSICAL)
def test_bluesky_routes_end_at_the_goals(
    loaded: dict[str, tuple[Scenario, dict[str, Any]]], name: str
) -> None:
    scenario, report = loaded[name]
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    aircraft = {a["id"]: a for a in report["aircraft"]}
    for agent in scenario.agents:
        ac = aircraft[agent.id.upper()]
        dest = ac["route"][-1]
        goal_alt = w.origin_alt_m - agent.goal_m[2]
        ned = frame.geodetic_to_ned(dest["lat_deg"], dest["lon_deg"], goal_alt)
        assert np.linalg.norm(ned[:2] - np.array(agent.goal_m[:2])) < POSITION_TOL_M
        assert abs(ac["selalt_m"] - goal_alt) < ALTITUDE_TOL_M


def test_the_heading_conversion_matters_at_airliner_scale(
    loaded: dict[str, tuple[Scenario, dict[str, Any]]],
) -> None:
    """Without the meridian convergence, the A320 60 km west of the origin would be 0.58 deg off."""
    _, report = loaded["crossing_737_A320"]
    a320 = next(a for a in report["aircraft"] if a["id"] == "A320")
    assert abs(a320["hdg_deg"] - 90.0) > 5 * HEADING_TOL_DEG


FLIGHT_S = 120.0  # [s] BlueSky flies the exported head-on airliners this long
ALT_HOLD_TOL_M = 5.0  # [m] level at the goal altitude (DEST alone would plan a descent to 0 ft)


def test_bluesky_flies_the_exported_encounter_towards_the_goals(
    tmp_path: Path, bluesky_workdir: Path
) -> None:
    scenario = load_scenario(scenarios_dir() / "headon_737.toml")
    path = tmp_path / "headon_737.scn"
    path.write_text(scenario_to_scn(scenario, "headon_737"), encoding="utf-8")
    (report,) = run_bluesky([path], bluesky_workdir, seconds=FLIGHT_S)
    assert report["simt_s"] >= FLIGHT_S
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    aircraft = {a["id"]: a for a in report["aircraft"]}
    for agent in scenario.agents:
        ac = aircraft[agent.id.upper()]
        now = frame.geodetic_to_ned(ac["lat_deg"], ac["lon_deg"], ac["alt_m"])
        start_to_goal = np.linalg.norm(np.subtract(agent.goal_m, agent.position_m)[:2])
        now_to_goal = np.linalg.norm((np.array(agent.goal_m) - now)[:2])
        # closed in on the goal by at least 95 % of the straight-line distance flown
        assert start_to_goal - now_to_goal > 0.95 * speed_of(agent) * FLIGHT_S
        assert abs(ac["alt_m"] - (w.origin_alt_m - agent.goal_m[2])) < ALT_HOLD_TOL_M
