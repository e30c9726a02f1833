"""``atm-dnf import bluesky``: a hand-written .scn file, its numbers, its problems, round trips."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.cli.main import main
from atm_dnf.geodesy import LocalFrame
from atm_dnf.interop.bluesky_export import scenario_to_scn
from atm_dnf.interop.bluesky_import import import_scn
from atm_dnf.interop.frames import true_heading_deg
from atm_dnf.paths import scenarios_dir
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import AgentSpec, Scenario
from atm_dnf.units import FT_M

KT = 0.514444  # [m/s] BlueSky's knot
DEG_TOL = 1e-9  # [deg] lat/lon read back through the scenario's frame
ALT_TOL_M = 1e-6
HEADING_TOL_DEG = 1e-6
SPEED_TOL_MPS = 1e-6

HAND_WRITTEN = """\
# A hand-written BlueSky scenario: three aircraft near Amsterdam.
# Types B738 (-> 737), A320, C172 (-> c172p); FL and ft altitudes; Mach and kts speeds.
00:00:00.00>PAN 52.3,4.8
00:00:00.00>ZOOM 2
00:00:00.00>ASAS ON
00:00:00.00>RESO MVP
00:00:00.00>DEFWPT GOALA 52.60 5.20
00:00:00.00>CRE KL101,B738,52.10,4.60,045,FL300,M0.78   # Mach with its prefix
00:00:00.00>DEST KL101 GOALA
00:00:00.00>CRE EZY22 A320 52.55 4.55 120 31000 \\
    280  # kts CAS, on a continuation line
00:00:00.00>ADDWPT EZY22 52.40,5.00
00:00:00.00>ADDWPT EZY22 52.20 5.30 FL320
00:00:00.00>CRE PH1 C172 N52.30 E004.90 270 4500 100
00:00:00.00>ALT PH1 5500
00:00:00.00>DEST PH1 52.30,4.60
00:00:00.00>PH1 SPD 110
00:00:00.00>FF
00:05:00.00>HOLD
"""


def isa_temperature_k(h_m: float) -> float:
    return max(288.15 - 0.0065 * h_m, 216.65)


def mach_to_tas(mach: float, h_m: float) -> float:
    return mach * math.sqrt(1.4 * 287.05287 * isa_temperature_k(h_m))


def cas_to_tas(cas_mps: float, h_m: float) -> float:
    """ISA (BlueSky's constants): CAS -> impact pressure at sea level -> TAS at h."""
    t = isa_temperature_k(h_m)
    rho = 1.225 * (t / 288.15) ** 4.256848030018761 * math.exp(-max(0.0, h_m - 11000) / 6341.552161)
    p = rho * 287.05287 * t
    qc = 101325.0 * ((1 + 0.2 * (cas_mps / math.sqrt(1.4 * 101325.0 / 1.225)) ** 2) ** 3.5 - 1)
    return math.sqrt(2 * 1.4 / 0.4 * p / rho * ((qc / p + 1) ** (0.4 / 1.4) - 1))


@pytest.fixture()
def hand_file(tmp_path: Path) -> Path:
    path = tmp_path / "amsterdam.scn"
    path.write_text(HAND_WRITTEN, encoding="utf-8")
    return path


def geodetic(scenario: Scenario, point: tuple[float, float, float]) -> tuple[float, float, float]:
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    lat, lon, alt = frame.ned_to_geodetic(point)
    return float(lat), float(lon), float(alt)


def heading_deg(scenario: Scenario, agent: AgentSpec) -> float:
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    lat, lon, _ = geodetic(scenario, agent.position_m)
    return true_heading_deg(frame, lat, lon, agent.attitude_rad[2])


def test_hand_written_file_imports_with_the_files_numbers(
    tmp_path: Path, hand_file: Path, capsys
) -> None:
    out = tmp_path / "amsterdam.toml"
    assert main(["import", "bluesky", str(hand_file), "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    ignored = [line for line in err if "ignored view/run commands" in line]
    assert len(ignored) == 1 and ignored[0].endswith("PAN, ZOOM, ASAS, RESO, FF, HOLD")
    notes = [line for line in err if "intermediate waypoint" in line]  # and the SPD target
    assert len(notes) == 1 and "PH1: SPD 110 (an autopilot target)" in notes[0]
    assert main(["validate", str(out)]) == 0
    scenario = load_scenario(out)
    agents = {a.id: a for a in scenario.agents}
    assert list(agents) == ["KL101", "EZY22", "PH1"]
    assert [a.aircraft for a in scenario.agents] == ["737", "A320", "c172p"]
    expected = {  # id: start lat, lon, alt [m], heading, TAS; goal lat, lon, alt [m]
        "KL101": (52.10, 4.60, 30000 * FT_M, 45.0, mach_to_tas(0.78, 30000 * FT_M),
                  52.60, 5.20, 30000 * FT_M),
        "EZY22": (52.55, 4.55, 31000 * FT_M, 120.0, cas_to_tas(280 * KT, 31000 * FT_M),
                  52.20, 5.30, 32000 * FT_M),
        "PH1": (52.30, 4.90, 4500 * FT_M, 270.0, cas_to_tas(100 * KT, 4500 * FT_M),
                52.30, 4.60, 5500 * FT_M),
    }  # fmt: skip
    for callsign, (lat, lon, alt, hdg, tas, glat, glon, galt) in expected.items():
        agent = agents[callsign]
        got = geodetic(scenario, agent.position_m)
        assert abs(got[0] - lat) < DEG_TOL and abs(got[1] - lon) < DEG_TOL
        assert abs(got[2] - alt) < ALT_TOL_M
        assert abs(heading_deg(scenario, agent) - hdg) < HEADING_TOL_DEG
        assert agent.speed_mps is not None and abs(agent.speed_mps - tas) < SPEED_TOL_MPS
        goal = geodetic(scenario, agent.goal_m)
        assert abs(goal[0] - glat) < DEG_TOL and abs(goal[1] - glon) < DEG_TOL
        assert abs(goal[2] - galt) < ALT_TOL_M
    # the header states origin, radius and duration, and every start and goal is inside
    text = out.read_text(encoding="utf-8")
    assert "# Geodetic origin" in text and "# World radius" in text and "# Duration" in text
    radius = scenario.world.radius_m
    for agent in scenario.agents:
        assert np.linalg.norm(agent.position_m) < radius
        assert np.linalg.norm(agent.goal_m) < radius


@pytest.mark.slow
def test_imported_scenario_flies(tmp_path: Path, hand_file: Path) -> None:
    from atm_dnf.run.execute import execute_run

    scenario = import_scn(hand_file).scenario
    outcome = execute_run(scenario, tmp_path / "run", plots=False)
    assert outcome.exit_code == 0
    import pandas as pd

    summary = pd.read_csv(tmp_path / "run" / "summary.csv")
    pairs = pd.read_csv(tmp_path / "run" / "pairs.csv")
    assert summary["arrived"].all()
    assert not pairs["violated"].any()


def test_unmapped_type_takes_a_profile_override(tmp_path: Path) -> None:
    path = tmp_path / "b744.scn"
    path.write_text(
        "00:00:00.00>CRE BA1 B744 51.0 0.0 90 FL350 M0.85\n00:00:00.00>DEST BA1 51.0 1.0\n",
        encoding="utf-8",
    )
    out = tmp_path / "b744.toml"
    assert main(["import", "bluesky", str(path), "--out", str(out)]) == 2
    assert main(["import", "bluesky", str(path), "--out", str(out), "--profile", "B744=737"]) == 0
    assert load_scenario(out).agents[0].aircraft == "737"


BAD = [
    ("00:00:00.00>CRE KL1 B738 52.0 4.0 90 FL300", 1, "CRE KL1 B738 52.0 4.0 90 FL300", "seven"),
    ("00:00:10.00>ALT KL1 FL200", 2, "ALT KL1 FL200", "time 0"),
    ("00:00:00.00>CRE XX1 B744 52.0 4.0 90 FL300 250", 2, "CRE XX1 B744", "--profile B744=NAME"),
    ("00:00:00.00>MCRE 10", 2, "MCRE 10", "can map"),
    ("00:00:00.00>ALT KL1 high", 2, "ALT KL1 high", "altitude"),
    ("00:00:00.00>DEST KL1 EHAM", 2, "DEST KL1 EHAM", "DEFWPT"),
    ("00:00:00.00>HDG KL1 090M", 2, "HDG KL1 090M", "magnetic"),
    ("0:00>CRE KL1", 2, "0:00>CRE KL1", "HH:MM:SS"),
]


@pytest.mark.parametrize(("line", "line_no", "shown", "why"), BAD)
def test_unmappable_command_is_one_line_with_file_line_and_command(
    tmp_path: Path, capsys, line: str, line_no: int, shown: str, why: str
) -> None:
    good = "00:00:00.00>CRE KL1 B738 52.0 4.0 90 FL300 250\n00:00:00.00>DEST KL1 52.5 4.5\n"
    text = (
        line + "\n" + good
        if line_no == 1
        else good.splitlines()[0] + "\n" + line + "\n" + good.splitlines()[1] + "\n"
    )
    path = tmp_path / "bad.scn"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "bad.toml"
    assert main(["import", "bluesky", str(path), "--out", str(out)]) == 2
    err = [e for e in capsys.readouterr().err.splitlines() if e]
    assert len(err) == 1, err
    assert err[0].startswith(f"{path}: line {line_no}: ") and shown in err[0] and why in err[0]
    assert not out.exists()


def test_aircraft_without_a_goal_is_refused(tmp_path: Path, capsys) -> None:
    path = tmp_path / "nogoal.scn"
    path.write_text("# none\n00:00:00.00>CRE KL1 B738 52.0 4.0 90 FL300 250\n", encoding="utf-8")
    assert main(["import", "bluesky", str(path), "--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err.strip()
    why = "expected a DEST or ADDWPT giving this aircraft's goal, got none"
    assert err == f"{path}: line 2: CRE KL1: {why}"


def test_import_does_not_overwrite_a_file_atm_dnf_did_not_make(
    tmp_path: Path, hand_file: Path, capsys
) -> None:
    out = tmp_path / "mine.toml"
    out.write_text("# my own notes\n", encoding="utf-8")
    assert main(["import", "bluesky", str(hand_file), "--out", str(out)]) == 2
    assert out.read_text(encoding="utf-8") == "# my own notes\n"
    assert "not overwritten" in capsys.readouterr().err
    fresh = tmp_path / "fresh.toml"
    assert main(["import", "bluesky", str(hand_file), "--out", str(fresh)]) == 0
    assert main(["import", "bluesky", str(hand_file), "--out", str(fresh)]) == 0  # ours: rewritten


ROUND_TRIP = ["crossing_737_A320", "ring_6_c172p", "headon_c172p"]
ROUND_TRIP_POSITION_TOL_M = 0.01  # 8 decimals of a degree: 1.1 mm
ROUND_TRIP_ALT_TOL_M = 0.005  # feet with 2 decimals: 3 mm
ROUND_TRIP_HEADING_TOL_DEG = 1e-4  # 4 decimals
ROUND_TRIP_SPEED_TOL_MPS = 0.001  # kts CAS with 3 decimals: 0.26 mm/s


@pytest.mark.parametrize("name", ROUND_TRIP)
def test_export_then_import_gives_back_starts_and_goals(tmp_path: Path, name: str) -> None:
    original = load_scenario(scenarios_dir() / f"{name}.toml")
    scn = tmp_path / f"{name}.scn"
    scn.write_text(scenario_to_scn(original, name), encoding="utf-8")
    back = import_scn(scn).scenario
    assert [a.id.upper() for a in original.agents] == [a.id for a in back.agents]
    for a, b in zip(original.agents, back.agents, strict=True):
        assert a.aircraft == b.aircraft
        for pa, pb in ((a.position_m, b.position_m), (a.goal_m, b.goal_m)):
            ga, gb = geodetic(original, pa), geodetic(back, pb)
            w = original.world
            frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
            horizontal = frame.geodetic_to_ned(*gb) - frame.geodetic_to_ned(*ga)
            assert np.hypot(horizontal[0], horizontal[1]) < ROUND_TRIP_POSITION_TOL_M
            assert abs(ga[2] - gb[2]) < ROUND_TRIP_ALT_TOL_M
        assert abs(heading_deg(original, a) - heading_deg(back, b)) < ROUND_TRIP_HEADING_TOL_DEG
        assert a.speed_mps is not None and b.speed_mps is not None
        assert abs(a.speed_mps - b.speed_mps) < ROUND_TRIP_SPEED_TOL_MPS
