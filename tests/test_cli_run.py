"""``atm-dnf run`` and the command line's exit codes (0 / 2 / 3)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from atm_dnf.cli.main import main
from atm_dnf.paths import scenarios_dir

SHORT = """
schema_version = 1
name = "short_headon"
[world]
radius_m = 1.0
[simulation]
duration_s = 0.5
physics_hz = 200
planner_hz = 200
log_hz = 20
[[agents]]
id = "A"
radius_m = 0.05
position_m = [-0.5, 0.0, 0.0]
goal_m = [0.5, 0.0, 0.0]
[[agents]]
id = "B"
radius_m = 0.05
position_m = [0.5, 0.02, 0.0]
attitude_deg = [0.0, 0.0, 180.0]
goal_m = [-0.5, 0.02, 0.0]
goal_attitude_deg = [0.0, 180.0]
"""


@pytest.fixture()
def short_scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_run_writes_the_run_folder_and_figures(
    short_scenario: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "run"
    assert main(["run", str(short_scenario), "--out", str(out), "--seed", "7"]) == 0
    printed = capsys.readouterr().out
    assert str(out / "plots") in printed
    for name in (
        "manifest.json",
        "states.csv",
        "summary.csv",
        "pairs.csv",
        "events.csv",
        "scenario.toml",
    ):
        assert (out / name).is_file(), name
    assert len(list((out / "plots").glob("*.png"))) >= 3
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "ok" and manifest["seed"] == 7 and manifest["model"] == "kinematic"
    assert set(manifest["versions"]) >= {"numpy", "jsbsim", "pymavlink"}
    states = pd.read_csv(out / "states.csv")
    assert states["t_s"].max() == pytest.approx(0.5)
    assert sorted(states["agent"].unique()) == ["A", "B"]
    # the written scenario is itself a valid, equivalent scenario
    assert main(["validate", str(out / "scenario.toml")]) == 0


def test_jsbsim_override_on_a_scenario_without_aircraft_is_refused(
    short_scenario: Path, capsys
) -> None:
    assert main(["run", str(short_scenario), "--model", "jsbsim"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(str(short_scenario) in line for line in err)
    assert any("aircraft" in line for line in err)


@pytest.mark.parametrize(
    "argv",
    [
        ["run"],
        ["run", "x.toml", "--model", "boeing"],
        ["run", "x.toml", "--seed", "-1"],
        ["run", "x.toml", "--seed", "abc"],
        ["frobnicate"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_missing_scenario_file_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.toml" in err[0]


def test_python_dash_m_runs_the_cli() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "atm_dnf", "validate", str(scenarios_dir() / "seed_4agents.toml")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ok (4 agents)" in proc.stdout
    help_proc = subprocess.run(
        [sys.executable, "-m", "atm_dnf", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert help_proc.returncode == 0
    for command in ("validate", "run"):
        assert command in help_proc.stdout
