"""Checks of a scenario that relate several keys (after each key passed alone).

Called by :func:`atm_dnf.scenario.loader.parse_scenario` on the checked but
not yet built tables, so that a bad value is reported once (by the key check)
and never again by a check that depends on it.

Workspace rule: an agent's start and goal CENTRES must lie strictly inside the
sphere of ``world.radius_m``. The sphere of the agent itself may cross the
boundary: in the paper's own Section V start, agent 2 at (0, -0.9, -0.4) has
|p| = 0.985 and radius 0.05, so its sphere reaches 1.035 > r_world = 1 (the
workspace obstacle beta_0 is then negative at t = 0). Requiring the whole
sphere inside would reject the paper's scenario.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from atm_dnf.errors import InputError
from atm_dnf.paths import aircraft_dir
from atm_dnf.scenario.fields import Problems, show
from atm_dnf.scenario.loader import INVALID, Parsed, field_value, key_of
from atm_dnf.scenario.model import (
    AgentSpec,
    IntruderSpec,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)

_TICK_TOLERANCE = 1e-9
#: JSBSim's frame rate [Hz] (= atm_dnf.dynamics.jsbsim_fdm.JSBSIM_HZ, not imported so that
#: validating a scenario does not load JSBSim; a test checks they agree).
JSBSIM_HZ = 120
"""[-] relative tolerance on physics_hz / rate_hz being a whole number."""

_AIRCRAFT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def check_consistency(parsed: Parsed, problems: Problems) -> None:
    """Add the problems of cross-key rules to ``problems``."""
    sim = field_value(Scenario, parsed, "simulation")
    surv = field_value(Scenario, parsed, "surveillance")
    world = field_value(Scenario, parsed, "world")
    agents = field_value(Scenario, parsed, "agents")
    agents = [] if agents is INVALID else list(agents)
    if field_value(Scenario, parsed, "agents") is not INVALID and not agents:
        problems.add("agents", "at least one [[agents]] table", "none")
    _check_rates(sim, surv, problems)
    _check_jsbsim_rates(sim, problems)
    _check_policy(sim, agents, problems)
    _check_agents(world, agents, problems)
    _check_aircraft(agents, problems)
    _check_surveillance(surv, agents, problems)


def _get(cls: type, parsed: Any, name: str) -> Any:
    return field_value(cls, parsed, name)


def _given(parsed: Any, name: str) -> bool:
    return isinstance(parsed, dict) and name in parsed


def _shown(parsed: Any, name: str, value: object) -> str:
    return show(value) + ("" if _given(parsed, name) else " (the default)")


def _check_rates(sim: Any, surv: Any, problems: Problems) -> None:
    """Every rate must be physics_hz / (whole number of ticks)."""
    physics_hz = _get(SimulationSettings, sim, "physics_hz")
    if physics_hz is INVALID:
        return
    mavlink = _get(SurveillanceSettings, surv, "kind") == "mavlink"
    # A rate is checked where it is used: broadcasts exist with MAVLink surveillance
    # only (so a written-out default never fails). JSBSim's rates are checked below.
    rates: list[tuple[Any, str, str, bool]] = [
        (sim, "planner_hz", "simulation", True),
        (sim, "log_hz", "simulation", True),
        (surv, "rate_hz", "surveillance", mavlink),
    ]
    intruders = _get(SurveillanceSettings, surv, "intruders")
    if intruders is not INVALID:
        for i, item in enumerate(intruders):
            rates.append((item, "rate_hz", f"surveillance.intruders[{i}]", mavlink))
    for table, name, prefix, active in rates:
        if not active or table is INVALID:
            continue
        cls = IntruderSpec if "intruders" in prefix else _owner(prefix)
        rate = _get(cls, table, name)
        if rate is INVALID:
            continue
        ticks = physics_hz / rate
        if abs(ticks - round(ticks)) > _TICK_TOLERANCE * ticks or round(ticks) < 1:
            problems.add(
                f"{prefix}.{name}",
                f"a rate that divides simulation.physics_hz = {physics_hz} "
                "(a whole number of physics ticks)",
                _shown(table, name, rate),
            )


def _check_jsbsim_rates(sim: Any, problems: Problems) -> None:
    """model = "jsbsim": the simulation tick and the autopilot run on JSBSim's frames.

    Both must divide JSBSim's 120 Hz; they need not divide each other (the model
    counts autopilot frames from the reset, whatever the steps).
    """
    if _get(SimulationSettings, sim, "model") != "jsbsim":
        return
    for name in ("physics_hz", "autopilot_hz"):
        rate = _get(SimulationSettings, sim, name)
        if rate is INVALID:
            continue
        if rate <= 0 or JSBSIM_HZ % rate != 0:
            problems.add(
                f"simulation.{name}",
                f'a divisor of {JSBSIM_HZ} (JSBSim\'s rate) for model = "jsbsim"',
                _shown(sim, name, rate),
            )


def _owner(prefix: str) -> type:
    return SimulationSettings if prefix == "simulation" else SurveillanceSettings


def _check_policy(sim: Any, agents: list[Any], problems: Problems) -> None:
    """jsbsim needs the flyable policy; flyable (and jsbsim) need an aircraft per agent."""
    model = _get(SimulationSettings, sim, "model")
    policy = _get(SimulationSettings, sim, "speed_policy")
    if model == "jsbsim" and policy not in (INVALID, "flyable"):
        problems.add(
            "simulation.speed_policy",
            '"flyable" (required by model = "jsbsim")',
            _shown(sim, "speed_policy", policy),
        )
    if model == "jsbsim":
        reason = 'model = "jsbsim"'
    elif policy == "flyable":
        reason = 'speed_policy = "flyable"'
    else:
        return
    for i, agent in enumerate(agents):
        if agent is not INVALID and "aircraft" not in agent:
            problems.add(
                f"agents[{i}].aircraft",
                f"an aircraft profile name (required by {reason})",
                "nothing",
            )


def _check_agents(world: Any, agents: list[Any], problems: Problems) -> None:
    """Unique ids, elevations, workspace, no overlap at start or at the goals."""
    seen: dict[str, int] = {}
    for i, agent in enumerate(agents):
        ident = _get(AgentSpec, agent, "id")
        if ident is INVALID:
            continue
        if ident in seen:
            problems.add(
                f"agents[{i}].id", f"a unique id (agents[{seen[ident]}] is also)", show(ident)
            )
        else:
            seen[ident] = i
        for name, index in (("attitude_rad", 1), ("goal_attitude_rad", 0)):
            angles = _get(AgentSpec, agent, name)
            if angles is not INVALID and not abs(angles[index]) < math.pi / 2:
                problems.add(
                    key_of(agent, name, f"agents[{i}]"),
                    f"an elevation (value {index + 1}) strictly between -90 and 90 deg",
                    f"{math.degrees(angles[index]):.6g} deg",
                )
    radius = _get(World, world, "radius_m")
    for name, label in (("position_m", "start"), ("goal_m", "goal")):
        placed: list[tuple[int, tuple[float, ...], float]] = []
        for i, agent in enumerate(agents):
            centre = _get(AgentSpec, agent, name)
            if centre is INVALID:
                continue
            size = _get(AgentSpec, agent, "radius_m")
            if radius is not INVALID and not math.hypot(*centre) < radius:
                problems.add(
                    f"agents[{i}].{name}",
                    f"a {label} centre strictly inside the workspace "
                    f"(|p| < world.radius_m = {radius:g})",
                    f"|p| = {math.hypot(*centre):.6g}",
                )
            if size is INVALID:
                continue
            for j, other, other_size in placed:
                distance = math.dist(centre, other)
                if distance < size + other_size:
                    problems.add(
                        f"agents[{i}].{name}",
                        f"a {label} at least r_a + r_b = {size + other_size:.6g} m from "
                        f"agents[{j}] ({_get(AgentSpec, agents[j], 'id')})",
                        f"{distance:.6g} m",
                    )
            placed.append((i, centre, size))


def _profile_loader() -> Callable[[Path], object] | None:
    try:
        module = importlib.import_module("atm_dnf.aircraft_profiles")
    except ModuleNotFoundError:
        return None
    loader = getattr(module, "load_profile", None)
    return loader if callable(loader) else None


def _check_aircraft(agents: list[Any], problems: Problems) -> None:
    """Every named profile exists as ``aircraft_dir()/<name>.toml`` (and is valid).

    A missing profile is reported at every agent naming it; the problems of an
    existing but invalid profile are reported once, at the first agent naming it.
    """
    folder = aircraft_dir()
    known = sorted(p.stem for p in folder.glob("*.toml")) if folder.is_dir() else []
    loaded: set[str] = set()
    for i, agent in enumerate(agents):
        name = _get(AgentSpec, agent, "aircraft")
        if name in (INVALID, None):
            continue
        key = f"agents[{i}].aircraft"
        path = folder / f"{name}.toml"
        if not _AIRCRAFT_NAME.fullmatch(name) or not path.is_file():
            if known:
                expected = f"a profile in {folder.name}/ (one of {', '.join(known)})"
            else:
                expected = f"a profile file {folder / '<name>.toml'}"
            problems.add(key, expected, show(name))
            continue
        load_profile = _profile_loader()
        if load_profile is None or name in loaded:
            continue
        loaded.add(name)
        try:
            load_profile(path)
        except InputError as err:
            for line in err.problems:
                problems.add(key, f'a valid profile "{name}"', line)


def _check_surveillance(surv: Any, agents: list[Any], problems: Problems) -> None:
    """Signing needs a passphrase; a false_position intruder needs a real target."""
    if _get(SurveillanceSettings, surv, "signing") is True:
        passphrase = _get(SurveillanceSettings, surv, "key_passphrase")
        if passphrase is not INVALID and not passphrase.strip():
            problems.add(
                "surveillance.key_passphrase",
                "a non-empty passphrase (required by signing = true)",
                show(passphrase) if _given(surv, "key_passphrase") else "nothing",
            )
    intruders = _get(SurveillanceSettings, surv, "intruders")
    if intruders is INVALID:
        return
    ids: list[str] = []
    for agent in agents:
        ident = _get(AgentSpec, agent, "id")
        if ident is not INVALID and ident not in ids:
            ids.append(ident)
    for i, item in enumerate(intruders):
        if _get(IntruderSpec, item, "kind") != "false_position":
            continue
        target = _get(IntruderSpec, item, "target")
        if target is INVALID:
            continue
        if target not in ids:
            problems.add(
                f"surveillance.intruders[{i}].target",
                'an agent id (required by kind = "false_position"; one of ' + ", ".join(ids) + ")",
                "nothing" if target is None else show(target),
            )
