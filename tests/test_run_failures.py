"""Failures are results: each 6-DOF failure kind, forced, ends ``atm-dnf run`` with exit 3,
the reason in manifest.json and events.csv, and the log up to the failure kept."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pandas as pd
import pytest

import atm_dnf.scenario.aircraft as profiles_module
from atm_dnf.cli.main import main
from atm_dnf.profiles import AircraftProfile

SCENARIO = """
schema_version = 1
name = "forced_failure"
[world]
radius_m = 6000.0
origin_alt_m = {origin_alt_m}
[simulation]
model = "jsbsim"
speed_policy = "flyable"
duration_s = {duration_s}
physics_hz = 120
planner_hz = 10
autopilot_hz = 30
log_hz = 10
[[agents]]
id = "A"
radius_m = 150.0
position_m = [0.0, 0.0, 0.0]
goal_m = [4000.0, 0.0, {goal_z_m}]
aircraft = "c172p"
speed_mps = {speed_mps}
[[agents]]
id = "B"
radius_m = 150.0
position_m = [0.0, 3000.0, 0.0]
goal_m = [4000.0, 3000.0, 0.0]
aircraft = "c172p"
"""


def write(tmp_path: Path, **values: float) -> Path:
    params = {"origin_alt_m": 1500.0, "duration_s": 30.0, "goal_z_m": 0.0, "speed_mps": 50.0}
    params.update(values)
    path = tmp_path / "forced.toml"
    path.write_text(SCENARIO.format(**params))
    return path


def patch_c172p(monkeypatch: pytest.MonkeyPatch, **changes: dict[str, float]) -> None:
    """Every load of the c172p profile returns a modified copy (bypassing validation)."""
    original = profiles_module.load_profile

    def load(name_or_path: str | Path) -> AircraftProfile:
        p = original(name_or_path)
        for part, fields in changes.items():
            p = dataclasses.replace(p, **{part: dataclasses.replace(getattr(p, part), **fields)})
        return p

    monkeypatch.setattr(profiles_module, "load_profile", load)


def run_failing(path: Path, out: Path, kind: str, agents: tuple[str, ...] = ("A",)) -> pd.DataFrame:
    """Run through the CLI; check exit 3, the manifest and events.csv name ``kind`` and
    one of ``agents`` (a patched profile applies to both aircraft)."""
    code = main(["run", str(path), "--out", str(out), "--no-plots"])
    assert code == 3
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert any(manifest["reason"].startswith(f"{kind}: {a}:") for a in agents), manifest["reason"]
    events = pd.read_csv(out / "events.csv", keep_default_na=False)
    assert kind in set(events["kind"]), events
    row = events[events["kind"] == kind].iloc[0]
    assert row["agent"] in agents
    return pd.read_csv(out / "states.csv")


def test_trim_failure(tmp_path: Path) -> None:
    states = run_failing(write(tmp_path, speed_mps=120.0), tmp_path / "run", "trim_failure")
    assert len(states) == 0  # it failed at the start: nothing to log, the folder exists


def test_ground_contact_keeps_the_log(tmp_path: Path) -> None:
    # 100 m above the ground with the goal 2 km below it: the planner descends at the limit.
    path = write(tmp_path, origin_alt_m=100.0, goal_z_m=2000.0, duration_s=60.0)
    states = run_failing(path, tmp_path / "run", "ground_contact")
    a = states[states["agent"] == "A"]
    assert 5.0 < a["t_s"].max() < 60.0  # logged up to the failure
    assert a["z_m"].max() > 40.0  # it had descended below 60 m above ground


def test_stall(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # An envelope that lets the planner ask for 14 m/s (the c172p flies level down to 26).
    patch_c172p(
        monkeypatch, envelope={"min_speed_mps": 12.0, "max_speed_mps": 14.0, "max_accel_mps2": 2.0}
    )
    states = run_failing(write(tmp_path), tmp_path / "run", "stall", ("A", "B"))
    assert len(states) > 0


def test_loss_of_control(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    patch_c172p(monkeypatch, gains={"bank_kp": -3.5, "bank_kd": -0.7})
    run_failing(write(tmp_path), tmp_path / "run", "loss_of_control", ("A", "B"))


def test_non_finite(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    patch_c172p(monkeypatch, gains={"pitch_kp": math.nan})
    run_failing(write(tmp_path), tmp_path / "run", "non_finite", ("A", "B"))
