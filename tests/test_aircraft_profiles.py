"""Aircraft profiles: shipped ones load and are consistent; bad ones give one line per problem."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.errors import InputError
from atm_dnf.paths import aircraft_dir
from atm_dnf.profiles import G_MPS2, load_profile
from atm_dnf.scenario.aircraft import envelope_for_agents
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)

SHIPPED = ("c172p", "737", "A320")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_profile_loads_and_is_consistent(name: str) -> None:
    p = load_profile(name)
    env = p.envelope
    assert p.jsbsim_model == name
    assert env.min_speed_mps < env.cruise_speed_mps < env.max_speed_mps
    # The turn-rate limit is flyable within the bank limit at every envelope speed.
    assert env.max_turn_rate_radps <= G_MPS2 * math.tan(env.max_bank_rad) / env.max_speed_mps
    assert p.capture_radius_m >= env.min_turn_radius_m
    # The envelope sits inside what JSBSim measured (the [measured] table).
    m = p.measured
    assert env.min_speed_mps > m["level_min_speed_mps"]
    assert env.max_speed_mps < m["level_max_speed_mps"]
    assert math.degrees(env.max_climb_rad) < min(m["climb_at_cruise_deg"], m["climb_at_max_deg"])
    assert math.degrees(env.max_descent_rad) < m["descent_at_cruise_deg"]
    assert env.max_accel_mps2 < min(m["accel_full_throttle_mps2"], m["decel_idle_mps2"])
    assert env.min_trim_alt_m <= env.reference_alt_m <= env.max_trim_alt_m <= m["max_trim_alt_m"]


def test_load_by_path_equals_load_by_name() -> None:
    assert load_profile(aircraft_dir() / "c172p.toml") == load_profile("c172p")


def write_variant(tmp_path: Path, replace: dict[str, str]) -> Path:
    text = (aircraft_dir() / "c172p.toml").read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "x.toml"
    path.write_text(text)
    return path


def test_every_problem_is_one_line_naming_file_and_key(tmp_path: Path) -> None:
    path = write_variant(
        tmp_path,
        {
            "max_bank_deg = 30.0": "max_bank_deg = -3",
            "speed_kp = 0.15": 'speed_kp = "fast"',
            "min_agl_m = 30.0": "min_agl_m = 30.0\nmin_agl_ft = 100",
            'engine = "piston"': 'engine = "rocket"',
        },
    )
    with pytest.raises(InputError) as info:
        load_profile(path)
    problems = info.value.problems
    assert f"{path}: envelope.max_bank_deg: expected a positive number, got -3" in problems
    assert any(
        p.startswith(f"{path}: autopilot.speed_kp: expected a finite number >= 0") for p in problems
    )
    assert any(p.startswith(f"{path}: failure.min_agl_ft: expected a known key") for p in problems)
    assert any(p.startswith(f"{path}: jsbsim.engine: expected") for p in problems)
    assert len(problems) == 4
    assert all("\n" not in p for p in problems)


def test_shipped_file_is_named_relative_to_aircraft_dir(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_profile("no_such_aircraft")
    assert info.value.problems[0].startswith(
        "aircraft/no_such_aircraft.toml: (file): expected a readable"
    )


@pytest.mark.parametrize(
    ("replace", "key"),
    [
        ({"cruise_speed_mps = 50.0": "cruise_speed_mps = 70.0"}, "envelope.cruise_speed_mps"),
        (
            {"max_turn_rate_degps = 5.5": "max_turn_rate_degps = 9.0"},
            "envelope.max_turn_rate_degps",
        ),
        ({"radius_m = 700.0": "radius_m = 600.0"}, "capture.radius_m"),
        ({"min_pitch_deg = -30.0": "min_pitch_deg = 30.0"}, "failure.min_pitch_deg"),
        ({"[capture]\nradius_m = 700.0\n": ""}, "capture"),
        ({"schema_version = 1": "schema_version = 2"}, "schema_version"),
        ({"position_feedback = false": "position_feedback = 0"}, "autopilot.position_feedback"),
    ],
)
def test_relations_and_types_are_checked(tmp_path: Path, replace: dict[str, str], key: str) -> None:
    with pytest.raises(InputError) as info:
        load_profile(write_variant(tmp_path, replace))
    assert any(f": {key}: expected" in p for p in info.value.problems), info.value.problems


def scenario_with(aircraft: list[str | None]) -> Scenario:
    agents = tuple(
        AgentSpec(
            f"A{i}",
            100.0,
            (1000.0 * i, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (0.0, 5000.0, 0.0),
            (0.0, 0.0),
            a,
        )
        for i, a in enumerate(aircraft)
    )
    return Scenario(
        "t",
        World(50_000.0),
        SimulationSettings(speed_policy="flyable"),
        PlannerParams(),
        SurveillanceSettings(),
        agents,
    )


def test_envelope_for_agents_has_one_row_per_agent() -> None:
    env = envelope_for_agents(scenario_with(["c172p", "737", "c172p"]))
    assert env.n_agents == 3
    np.testing.assert_allclose(env.cruise_speed_mps, [50.0, 230.0, 50.0])
    np.testing.assert_allclose(env.max_bank_rad, np.radians([30.0, 25.0, 30.0]))


def test_envelope_for_agents_reports_missing_aircraft() -> None:
    with pytest.raises(InputError) as info:
        envelope_for_agents(scenario_with(["c172p", None]))
    assert info.value.problems == [
        "t: agents[1].aircraft: expected an aircraft profile name, got nothing"
    ]
