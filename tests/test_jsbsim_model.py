"""JSBSimModel specifics: time splitting, diagnostics, building from a scenario."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.dynamics.jsbsim_fdm import SAMPLE_PROPERTIES, FdmSample
from atm_dnf.dynamics.jsbsim_model import DIAGNOSTIC_COLUMNS, JSBSimModel
from atm_dnf.errors import InputError
from atm_dnf.geodesy import LocalFrame
from atm_dnf.paths import scenarios_dir
from atm_dnf.profiles import envelope_of_profiles, load_profile
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.state import Commands, FleetState

ORIGIN = LocalFrame(37.62, -122.38, 1500.0)


def model(envelope: bool = True) -> JSBSimModel:
    profiles = [load_profile("c172p")] * 2
    return JSBSimModel(profiles, ORIGIN, envelope_of_profiles(profiles) if envelope else None)


def start() -> FleetState:
    return FleetState(
        np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, 0.0]]), np.zeros((2, 3)), np.full(2, 50.0)
    )


def cmd(u: float, el: float, az: float) -> Commands:
    return Commands(np.full(2, u), np.tile([0.0, el, az], (2, 1)))


@pytest.mark.parametrize("envelope", [False, True])
def test_result_does_not_depend_on_how_time_is_split(envelope: bool) -> None:
    """Four steps of 1/120 s equal one of 1/30 s, bit for bit (autopilot ticks are
    counted in JSBSim steps from the reset)."""
    a, b = model(envelope), model(envelope)
    a.reset(start())
    b.reset(start())
    c = cmd(55.0, 0.02, 0.05)
    for _ in range(90):
        sa = a.step(c, 1.0 / 30.0)
        for _ in range(4):
            sb = b.step(c, 1.0 / 120.0)
        assert np.array_equal(sa.position_m, sb.position_m)
        assert np.array_equal(sa.orientation_rad, sb.orientation_rad)
        assert np.array_equal(sa.speed_mps, sb.speed_mps)


def test_acceleration_limit_is_flown_at_physics_rate_steps() -> None:
    """Stepping at 1/120 s, a +5 m/s command ramps the reference at the 0.3 m/s^2 limit."""
    m = model()
    m.reset(start())
    c = cmd(55.0, 0.0, 0.0)
    for _ in range(10 * 120):
        m.step(c, 1.0 / 120.0)
    diag = m.diagnostics()
    np.testing.assert_allclose(diag["ref_speed_mps"], 53.0, atol=0.05)
    assert m.last_saturated.all()  # the acceleration limit is active


def test_diagnostics_columns_have_units_and_shapes() -> None:
    m = model()
    m.reset(start())
    m.step(cmd(500.0, 0.0, 1.0), 1.0 / 30.0)
    diag = m.diagnostics()
    assert sorted(diag) == sorted(DIAGNOSTIC_COLUMNS.values())
    for name, values in diag.items():
        assert values.shape == (2,), name
        assert name.endswith(("_mps", "_radps", "_rad", "_m", "_saturated")), name
    env = envelope_of_profiles([load_profile("c172p")])
    np.testing.assert_allclose(diag["flown_u_mps"], env.max_speed_mps[0])
    np.testing.assert_allclose(diag["flown_omega_azimuth_radps"], env.max_turn_rate_radps[0])
    assert diag["envelope_saturated"].all()


def scenario(**sim: object) -> Scenario:
    agents = (
        AgentSpec(
            "A",
            150.0,
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
            (5000.0, 0.0, 0.0),
            (0.0, 0.0),
            "c172p",
            45.0,
        ),
        AgentSpec(
            "B",
            150.0,
            (0.0, 3000.0, 0.0),
            (0.0, 0.0, math.pi),
            (0.0, -2000.0, 0.0),
            (0.0, 0.0),
            "c172p",
        ),
    )
    settings = dataclasses.replace(
        SimulationSettings(model="jsbsim", speed_policy="flyable", physics_hz=120, planner_hz=10),
        **sim,
    )
    return Scenario(
        "s",
        World(6000.0, 37.62, -122.38, 1500.0),
        settings,
        PlannerParams(),
        SurveillanceSettings(),
        agents,
    )


def test_from_scenario_uses_origin_speeds_and_rates() -> None:
    sc = scenario(autopilot_hz=40)
    m = JSBSimModel.from_scenario(sc, envelope_of_profiles([load_profile("c172p")] * 2))
    assert m.autopilot_hz == 40
    assert m.default_speed_mps == [45.0, 50.0]  # given, else the profile's cruise
    s = m.reset(
        FleetState(
            np.array([a.position_m for a in sc.agents]),
            np.array([a.attitude_rad for a in sc.agents]),
            np.zeros(2),
        )
    )
    np.testing.assert_allclose(s.speed_mps, [45.0, 50.0], atol=1e-6)
    np.testing.assert_allclose(s.position_m, [[0.0, 0.0, 0.0], [0.0, 3000.0, 0.0]], atol=1e-3)
    assert s.orientation_rad[1, 2] == pytest.approx(math.pi, abs=1e-3)


def test_loader_rejects_rates_that_do_not_fit_120_hz(tmp_path: Path) -> None:
    """The rate rule lives in the loader (one validator); the model only asserts it."""
    text = (scenarios_dir() / "headon_c172p.toml").read_text()
    path = tmp_path / "rates.toml"
    path.write_text(
        text.replace("physics_hz = 120", "physics_hz = 100").replace(
            "autopilot_hz = 30", "autopilot_hz = 50"
        )
    )
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert any("simulation.autopilot_hz" in p for p in info.value.problems)
    assert any("simulation.physics_hz" in p for p in info.value.problems)
    with pytest.raises(ValueError, match="autopilot_hz"):
        JSBSimModel.from_scenario(scenario(autopilot_hz=50, physics_hz=100, planner_hz=10), None)


def test_tick_and_autopilot_rates_need_only_divide_120_hz() -> None:
    """A 10 Hz simulation tick with a 30 Hz autopilot (the benchmark's) is accepted."""
    m = JSBSimModel.from_scenario(scenario(autopilot_hz=30, physics_hz=10, planner_hz=10), None)
    assert m.autopilot_hz == 30


def test_loader_accepts_a_tick_slower_than_the_autopilot(tmp_path: Path) -> None:
    text = (scenarios_dir() / "headon_c172p.toml").read_text()
    assert "physics_hz = 120" in text
    path = tmp_path / "headon_10hz.toml"
    path.write_text(text.replace("physics_hz = 120", "physics_hz = 10"))
    sc = load_scenario(path)
    assert (sc.simulation.physics_hz, sc.simulation.autopilot_hz) == (10, 30)


def test_a_10_hz_tick_flies_the_same_trajectories_as_120_hz() -> None:
    """JSBSim integrates at 120 Hz and the autopilot runs inside the model either way."""
    base = load_scenario(scenarios_dir() / "headon_c172p.toml")
    results = []
    for physics_hz in (120, 10):
        sim = dataclasses.replace(base.simulation, physics_hz=physics_hz, duration_s=40.0)
        results.append(Simulation(dataclasses.replace(base, simulation=sim)).run())
    fine, coarse = results
    assert fine.status == coarse.status == "ok"
    np.testing.assert_array_equal(fine.t_s, coarse.t_s)
    np.testing.assert_array_equal(fine.position_m, coarse.position_m)
    np.testing.assert_array_equal(fine.orientation_rad, coarse.orientation_rad)


#: FdmSample field suffix -> how the JSBSim property it is read from must end.
UNIT_SUFFIXES = {
    "_deg": "-deg",
    "_m": "-meters",
    "_ft": "-ft",
    "_fps": "-fps",
    "_radps": "-rad_sec",
    "_rad": "-rad",
}


def test_every_sample_field_names_its_property_and_unit() -> None:
    """The state is read by name: one property per FdmSample field, distinct, and each
    field's unit suffix is the unit JSBSim reads it in."""
    assert tuple(SAMPLE_PROPERTIES) == FdmSample._fields
    assert len(set(SAMPLE_PROPERTIES.values())) == len(SAMPLE_PROPERTIES)
    for field_name, prop in SAMPLE_PROPERTIES.items():
        suffix = next(s for s in UNIT_SUFFIXES if field_name.endswith(s))
        assert prop.endswith(UNIT_SUFFIXES[suffix]), (field_name, prop)


@pytest.mark.parametrize("backend", ["jsbsim", "python"])
def test_a_sample_is_what_the_fdm_holds(backend: str) -> None:
    """After a step, every FdmSample field equals its property read through the FDM."""
    m = JSBSimModel(
        [load_profile("c172p")] * 2,
        ORIGIN,
        envelope_of_profiles([load_profile("c172p")] * 2),
        autopilot_backend=backend,
    )
    m.reset(start())
    m.step(cmd(52.0, 0.01, 0.02), 0.5)
    assert m.backend.name == backend
    for ac in m.aircraft:
        sample = ac.read()
        for field_name, prop in SAMPLE_PROPERTIES.items():
            assert getattr(sample, field_name) == ac.fdm[prop], field_name
