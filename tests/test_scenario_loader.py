"""Scenario loader and writer: defaults, units, exact round trip, shipped files."""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.scenario import schema
from atm_dnf.scenario.loader import load_scenario, parse_scenario, save_scenario, scenario_to_toml
from atm_dnf.scenario.model import (
    AgentSpec,
    BurstLoss,
    IntruderSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.scenario.writer import degrees_exact

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

REPO = Path(__file__).resolve().parents[1]
SHIPPED = sorted(
    p
    for p in (REPO / "scenarios").rglob("*.toml")
    if not {"studies", "search"} & set(p.relative_to(REPO).parts)  # studies, search specs
)

ANGLE_TOL = 1e-15  # [rad] degrees -> radians is one correctly rounded multiplication

MINIMAL = """
schema_version = 1
name = "minimal"
[world]
radius_m = 2.0
[[agents]]
id = "A"
radius_m = 0.1
position_m = [-1.0, 0.0, 0.0]
goal_m = [1.0, 0.0, 0.0]
"""


def test_minimal_file_takes_the_dataclass_defaults() -> None:
    scenario = parse_scenario(tomllib.loads(MINIMAL), "minimal.toml")
    assert scenario.simulation == SimulationSettings()
    assert scenario.planner == PlannerParams()
    assert scenario.surveillance == SurveillanceSettings()
    assert scenario.world == World(radius_m=2.0)
    assert scenario.description == ""
    assert scenario.agents == (
        AgentSpec(
            id="A",
            radius_m=0.1,
            position_m=(-1.0, 0.0, 0.0),
            attitude_rad=(0.0, 0.0, 0.0),
            goal_m=(1.0, 0.0, 0.0),
            goal_attitude_rad=(0.0, 0.0),
        ),
    )
    assert scenario.source is None  # a str source names problems only


def test_degrees_in_the_file_become_radians() -> None:
    text = MINIMAL.replace(
        "goal_m = [1.0, 0.0, 0.0]",
        "goal_m = [1.0, 0.0, 0.0]\nattitude_deg = [10.0, -20.0, 135.0]\n"
        "goal_attitude_deg = [5, -90.5]",
    ).replace("-90.5", "-170.5")
    agent = parse_scenario(tomllib.loads(text)).agents[0]
    expected = (math.radians(10.0), math.radians(-20.0), math.radians(135.0))
    np.testing.assert_allclose(agent.attitude_rad, expected, rtol=0, atol=ANGLE_TOL)
    np.testing.assert_allclose(
        agent.goal_attitude_rad, (math.radians(5), math.radians(-170.5)), rtol=0, atol=ANGLE_TOL
    )
    assert all(isinstance(x, float) for x in agent.goal_attitude_rad)


def test_radian_keys_are_accepted_unchanged() -> None:
    text = MINIMAL + "attitude_rad = [0.1, 0.2, 0.3]\ngoal_attitude_rad = [0.0, 3.0]\n"
    agent = parse_scenario(tomllib.loads(text)).agents[0]
    assert agent.attitude_rad == (0.1, 0.2, 0.3)
    assert agent.goal_attitude_rad == (0.0, 3.0)


def test_integers_in_float_fields_become_floats() -> None:
    scenario = parse_scenario(tomllib.loads(MINIMAL.replace("radius_m = 2.0", "radius_m = 2")))
    assert scenario.world.radius_m == 2.0
    assert isinstance(scenario.world.radius_m, float)


def test_load_scenario_keeps_the_path(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text(MINIMAL, encoding="utf-8")
    assert load_scenario(path).source == path


def _rich_scenario(seed: int) -> Scenario:
    """A scenario with every optional part set, angles drawn in radians."""
    rng = np.random.default_rng(seed)
    agents = tuple(
        AgentSpec(
            id=f'X"{i}\\é',
            radius_m=float(rng.uniform(0.01, 0.05)),
            position_m=(float(rng.uniform(-0.5, 0.5)), 0.2 * i, -0.1),
            attitude_rad=tuple(float(a) for a in rng.uniform(-1.5, 1.5, 3)),  # type: ignore[arg-type]
            goal_m=(0.3, -0.2 * i, float(rng.uniform(-0.3, 0.3))),
            goal_attitude_rad=tuple(float(a) for a in rng.uniform(-1.5, 1.5, 2)),  # type: ignore[arg-type]
            aircraft=None,
            speed_mps=float(rng.uniform(0, 3)) if i else None,
        )
        for i in range(4)
    )
    return Scenario(
        name="rich",
        description='multi-line\n"quoted" \t tab and unicode: θ, ψ',
        world=World(radius_m=1.5, origin_lat_deg=-33.9, origin_lon_deg=151.2, origin_alt_m=0.0),
        simulation=SimulationSettings(
            duration_s=12.5, physics_hz=120, planner_hz=40, log_hz=20, autopilot_hz=60, seed=7,
            after_capture="continue", stop_when_all_arrived=True,
        ),
        planner=PlannerParams(
            collision_form="relations", k=3.25, k_phi=(1.0, 2.5, 1e-3), sensing_radius_m=0.4,
            capture_radius_m=0.05, f_form="quintic", workspace_form="smooth",
        ),
        surveillance=SurveillanceSettings(
            kind="mavlink", message="GLOBAL_POSITION_INT", rate_hz=4.0, latency_s=0.1,
            jitter_s=0.02, drop_prob=0.1, burst=BurstLoss(0.01, 0.3, 0.9),
            position_noise_m=1e-3, range_m=0.9, signing=True, key_passphrase="secret",
            intruders=(
                IntruderSpec(kind="ghost", position_m=(0.1, 0.2, 0.3), velocity_mps=(1, 0, 0)),
                IntruderSpec(kind="false_position", target=agents[1].id, offset_m=(0, 0.1, 0)),
            ),
        ),
        agents=agents,
    )  # fmt: skip


# The rich scenario sets every optional part, also those its kinds ignore (warned about).
@pytest.mark.filterwarnings("ignore::atm_dnf.errors.InputWarning")
@pytest.mark.parametrize("include_defaults", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_round_trip_is_exact(seed: int, include_defaults: bool) -> None:
    scenario = _rich_scenario(seed)
    text = scenario_to_toml(
        scenario, header="generated\nby a test", include_defaults=include_defaults
    )
    assert text.startswith("# generated\n# by a test\n")
    assert parse_scenario(tomllib.loads(text), "rt.toml") == scenario


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(REPO)))
def test_shipped_scenario_loads_and_round_trips(path: Path, tmp_path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.n_agents >= 1
    copy = load_scenario(save_scenario(scenario, tmp_path / "copy.toml"))
    assert copy == scenario
    # angles from degrees go back to degrees (no `*_rad = ...` key is written)
    assert re.search(r"^\w+_rad\s*=", scenario_to_toml(scenario), flags=re.MULTILINE) is None
    # readable: every vector on its own line, as in the hand-written files
    text = scenario_to_toml(scenario, header="a run folder's scenario.toml")
    assert text.startswith("# a run folder's scenario.toml\n\nschema_version = 1\n")
    assert re.search(r"^position_m = \[[^\n]+\]$", text, flags=re.MULTILINE) is not None
    assert re.search(r"\[\n", text) is None


def test_shipped_scenarios_exist() -> None:
    names = {p.stem for p in SHIPPED}
    assert {
        "seed_4agents",
        "relations_3agents",
        "headon_2agents",
        "crossing_90deg",
        "ring_6agents",
        "vertical_3agents",
    } <= names


def test_seed_scenario_is_the_papers_section_v() -> None:
    s = load_scenario(REPO / "scenarios" / "seed_4agents.toml")
    pi = math.pi
    assert [a.position_m for a in s.agents] == [
        (-0.9, 0.0, 0.3), (0.0, -0.9, -0.4), (0.6, 0.6, -0.4), (0.6, -0.6, -0.2),
    ]  # fmt: skip
    assert [a.goal_m for a in s.agents] == [
        (0.9, 0.0, -0.3), (0.0, 0.9, 0.2), (-0.6, -0.6, 0.2), (-0.6, 0.6, 0.4),
    ]  # fmt: skip
    azimuths = [a.attitude_rad[2] for a in s.agents]
    np.testing.assert_allclose(azimuths, [0, pi / 2, -3 * pi / 4, 3 * pi / 4], atol=ANGLE_TOL)
    goal_azimuths = [a.goal_attitude_rad[1] for a in s.agents]
    np.testing.assert_allclose(goal_azimuths, azimuths, atol=0)
    assert all(a.attitude_rad[:2] == (0.0, 0.0) and a.goal_attitude_rad[0] == 0.0 for a in s.agents)
    assert {a.radius_m for a in s.agents} == {0.05}
    assert s.world.radius_m == 1.0
    p = s.planner
    assert (p.collision_form, p.k, p.eps_nh, p.X, p.Y, p.k_u, p.k_z, p.k_phi, p.eps) == (
        "product", 2.0, 0.05, 0.05, 0.05, 1.0, 1.0, (2.0, 2.0, 2.0), 0.05,
    )  # fmt: skip
    sim = s.simulation
    assert (sim.model, sim.speed_policy, sim.duration_s) == ("kinematic", "paper", 20.0)
    assert (sim.physics_hz, sim.planner_hz, sim.log_hz) == (1000, 1000, 50)
    assert s.surveillance.kind == "ideal"


def test_degrees_exact_inverts_radians_whenever_possible() -> None:
    rng = np.random.default_rng(3)
    for d in np.round(rng.uniform(-360, 360, 2000), 3):
        x = math.radians(float(d))
        back = degrees_exact(x)
        assert back is not None and math.radians(back) == x
    assert degrees_exact(math.pi / 2) == 90.0


# Fields whose type check alone is enough (any finite value / any string is valid), or that
# are checked elsewhere (angles: consistency.py; tables: their own rules).
UNCONSTRAINED = {
    (Scenario, "world"), (Scenario, "simulation"), (Scenario, "planner"),
    (Scenario, "surveillance"), (Scenario, "agents"), (Scenario, "description"),
    (Scenario, "source"), (World, "origin_alt_m"),
    (SimulationSettings, "stop_when_all_arrived"), (PlannerParams, "mvp_vertical"),
    (SurveillanceSettings, "burst"), (SurveillanceSettings, "dead_reckoning"),
    (SurveillanceSettings, "signing"), (SurveillanceSettings, "key_passphrase"),
    (SurveillanceSettings, "intruders"), (IntruderSpec, "position_m"),
    (IntruderSpec, "velocity_mps"), (IntruderSpec, "offset_m"),
    (AgentSpec, "attitude_rad"), (AgentSpec, "goal_attitude_rad"),
}  # fmt: skip


@pytest.mark.parametrize(
    "cls",
    [Scenario, World, SimulationSettings, PlannerParams, SurveillanceSettings, BurstLoss,
     IntruderSpec, AgentSpec],
)  # fmt: skip
def test_every_field_has_a_rule_or_is_deliberately_unconstrained(cls: type) -> None:
    """A field added to model.py must get bounds/choices in schema.RULES (or be listed here)."""
    typing.get_type_hints(cls)  # every hint resolves
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in schema.RULES.get(cls, {}) and (cls, f.name) not in UNCONSTRAINED
    ]
    assert missing == []
