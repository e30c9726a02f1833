"""``atm-dnf export RUN --format kml|czml`` (and scn refusals): Google Earth and Cesium files."""

from __future__ import annotations

import dataclasses
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import czml3
import numpy as np
import pandas as pd
import pytest

from atm_dnf.cli.main import main
from atm_dnf.geodesy import LocalFrame
from atm_dnf.interop.kml import GX_NS, KML_NS
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.execute import execute_run
from atm_dnf.scenario.loader import load_scenario

NS = {"k": KML_NS, "gx": GX_NS}
POSITION_TOL_M = 0.01  # coordinates are written with 8 decimals of a degree (1.1 mm)
pytestmark = pytest.mark.xdist_group("interop_tracks")


@pytest.fixture(scope="module")
def collision_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """headon_2agents flown straight at each other (resolver none): one loss of separation."""
    scenario = load_scenario(scenarios_dir() / "headon_2agents.toml")
    scenario = dataclasses.replace(
        scenario,
        planner=dataclasses.replace(scenario.planner, resolver="none"),
        simulation=dataclasses.replace(
            scenario.simulation, duration_s=4.0, physics_hz=200, planner_hz=200
        ),
    )
    out = tmp_path_factory.mktemp("runs") / "collision"
    assert execute_run(scenario, out, plots=False).exit_code == 0
    assert pd.read_csv(out / "pairs.csv")["violated"].all()
    return out


def active_rows(run: Path) -> dict[str, pd.DataFrame]:
    states = pd.read_csv(run / "states.csv")
    states = states[states["active"].astype(bool)]
    return {agent: rows for agent, rows in states.groupby("agent")}


def test_kml_has_one_track_per_aircraft_with_every_point(collision_run: Path) -> None:
    out = collision_run / "tracks.kml"
    assert main(["export", str(collision_run), "--format", "kml", "--out", str(out)]) == 0
    root = ET.parse(out).getroot()
    tracks = root.findall(".//gx:Track", NS)
    rows = active_rows(collision_run)
    assert len(tracks) == 2 == len(rows)
    frame = LocalFrame(37.62, -122.38, 3000.0)  # the scenario model's default origin
    for mark in root.findall(".//k:Placemark[gx:Track]", NS):
        agent = mark.findtext("k:name", namespaces=NS)
        track = mark.find("gx:Track", NS)
        assert track is not None and agent in rows
        whens = track.findall("k:when", NS)
        coords = [tuple(map(float, c.text.split())) for c in track.findall("gx:coord", NS)]
        assert len(whens) == len(coords) == len(rows[agent])
        lon, lat, alt = np.array(coords).T
        ned = frame.geodetic_to_ned(lat, lon, alt)
        expected = rows[agent][["x_m", "y_m", "z_m"]].to_numpy()
        assert np.max(np.linalg.norm(ned - expected, axis=1)) < POSITION_TOL_M
    goals = root.findall(".//k:Folder[k:name='Goals']/k:Placemark", NS)
    assert len(goals) == 2
    losses = root.findall(".//k:Folder[k:name='Loss of separation']/k:Placemark", NS)
    assert len(losses) == 1
    assert len(losses[0].findall(".//k:LineString", NS)) == 2
    description = root.findtext("k:Document/k:description", namespaces=NS)
    assert description is not None and "default origin" in description


def test_czml_is_a_valid_packet_list(collision_run: Path) -> None:
    out = collision_run / "tracks.czml"
    assert main(["export", str(collision_run), "--format", "czml", "--out", str(out)]) == 0
    packets = json.loads(out.read_text(encoding="utf-8"))
    czml3.Document.model_validate(packets)  # the maintained CZML library's schema
    assert packets[0]["id"] == "document" and packets[0]["version"] == "1.0"
    assert "default origin" in packets[0]["description"]
    rows = active_rows(collision_run)
    aircraft = [p for p in packets if p["id"] in rows]
    assert len(aircraft) == 2
    for packet in aircraft:
        samples = packet["position"]["cartographicDegrees"]
        assert len(samples) == 4 * len(rows[packet["id"]])
        times = samples[0::4]
        assert np.all(np.diff(times) > 0)
        start, end = packet["availability"].split("/")
        assert start < end
    assert len([p for p in packets if p["id"].startswith("goal/")]) == 2
    assert len([p for p in packets if p["id"].startswith("loss/")]) == 2  # one per aircraft


def test_kml_needs_a_run_folder_and_spares_other_files(
    collision_run: Path, tmp_path: Path, capsys
) -> None:
    scenario = scenarios_dir() / "headon_2agents.toml"
    assert main(["export", str(scenario), "--format", "kml", "--out", str(tmp_path / "x.kml")]) == 2
    assert "expected a run folder" in capsys.readouterr().err
    theirs = tmp_path / "theirs.kml"
    theirs.write_text("<kml/>", encoding="utf-8")
    assert main(["export", str(collision_run), "--format", "kml", "--out", str(theirs)]) == 2
    assert theirs.read_text(encoding="utf-8") == "<kml/>"


def test_scn_export_of_a_paper_scale_scenario_is_refused_in_one_line(
    collision_run: Path, tmp_path: Path, capsys
) -> None:
    assert (
        main(["export", str(collision_run), "--format", "scn", "--out", str(tmp_path / "x.scn")])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "agents[0].aircraft: expected an aircraft profile" in err[0]
    assert not (tmp_path / "x.scn").exists()


def test_scn_export_default_path_sits_beside_the_scenario(tmp_path: Path) -> None:
    source = tmp_path / "headon_737.toml"
    source.write_text((scenarios_dir() / "headon_737.toml").read_text(encoding="utf-8"), "utf-8")
    assert main(["export", str(source), "--format", "scn"]) == 0
    text = (tmp_path / "headon_737.scn").read_text(encoding="utf-8")
    assert text.count(">CRE ") == 2 and text.count(">DEST ") == 2
