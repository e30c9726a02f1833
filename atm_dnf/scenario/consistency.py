"""Checks of a scenario that relate several keys (after each key passed alone).

Called by :func:`atm_dnf.scenario.loader.parse_scenario` on the checked but
not yet built tables, so that a bad value is reported once (by the key check)
and never again by a check that depends on it. Every check that a later
stage would make (the JSBSim model, MAVLink surveillance, the UDP transport,
the log's memory) is made here, so that what ``atm-dnf run`` would reject,
``atm-dnf validate`` rejects.

Workspace rule: an agent's start and goal CENTRES must lie strictly inside the
sphere of ``world.radius_m``. The sphere of the agent itself may cross the
boundary: in the paper's own Section V start, agent 2 at (0, -0.9, -0.4) has
|p| = 0.985 and radius 0.05, so its sphere reaches 1.035 > r_world = 1 (the
workspace obstacle beta_0 is then negative at t = 0). Requiring the whole
sphere inside would reject the paper's scenario.
"""

from __future__ import annotations

import math
import re
from typing import Any

from atm_dnf.errors import InputError
from atm_dnf.paths import aircraft_dir
from atm_dnf.profiles import JSBSIM_HZ, load_profile
from atm_dnf.scenario.applicability import ALL_INTRUDER_FIELDS, INTRUDER_FIELDS, USED_ONLY_WITH
from atm_dnf.scenario.memory import (
    MEMORY_FRACTION,
    available_memory_bytes,
    estimate_run_bytes,
    gib,
)
from atm_dnf.scenario.model import (
    MAVLINK_MAX_FLEET,
    AgentSpec,
    IntruderSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.scenario.schema import SCENARIO_SCHEMA
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.rules import show
from atm_dnf.validation.tables import INVALID, field_default, field_value, given, key_of

_TICK_TOLERANCE = 1e-9
"""[-] relative tolerance on physics_hz / rate_hz being a whole number."""

_AIRCRAFT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")

_TABLES: dict[str, type] = {
    "world": World,
    "simulation": SimulationSettings,
    "planner": PlannerParams,
    "surveillance": SurveillanceSettings,
}


def check_consistency(parsed: Any, problems: Problems) -> None:
    """Add the problems (and warnings) of cross-key rules to ``problems``."""
    sim = _get(Scenario, parsed, "simulation")
    surv = _get(Scenario, parsed, "surveillance")
    world = _get(Scenario, parsed, "world")
    agents_value = _get(Scenario, parsed, "agents")
    agents = [] if agents_value is INVALID else list(agents_value)
    if agents_value is not INVALID and not agents:
        problems.add("agents", "at least one [[agents]] table", "none")
    _check_rates(sim, surv, problems)
    _check_jsbsim_rates(sim, problems)
    _check_policy(sim, agents, problems)
    _check_agents(world, agents, problems)
    _check_aircraft(agents, problems)
    _check_autopilot_backend(sim, agents, problems)
    _check_surveillance(surv, agents, problems)
    _check_mavlink_ids(surv, agents_value, problems)
    _check_memory(sim, surv, agents_value, problems)
    _check_ignored(parsed, agents, problems)


def _get(cls: type, parsed: Any, name: str) -> Any:
    return field_value(SCENARIO_SCHEMA, cls, parsed, name)


def _shown(parsed: Any, name: str, value: object) -> str:
    return show(value) + ("" if given(parsed, name) else " (the default)")


def _check_rates(sim: Any, surv: Any, problems: Problems) -> None:
    """Every rate must be physics_hz / (whole number of ticks)."""
    physics_hz = _get(SimulationSettings, sim, "physics_hz")
    if physics_hz is INVALID:
        return
    mavlink = _get(SurveillanceSettings, surv, "kind") == "mavlink"
    # A rate is checked where it is used: broadcasts exist with MAVLink surveillance
    # only (so a written-out default never fails). JSBSim's rates are checked below.
    rates: list[tuple[type, Any, str, str, bool]] = [
        (SimulationSettings, sim, "planner_hz", "simulation", True),
        (SimulationSettings, sim, "log_hz", "simulation", True),
        (SurveillanceSettings, surv, "rate_hz", "surveillance", mavlink),
    ]
    intruders = _get(SurveillanceSettings, surv, "intruders")
    if intruders is not INVALID:
        for i, item in enumerate(intruders):
            rates.append((IntruderSpec, item, "rate_hz", f"surveillance.intruders[{i}]", mavlink))
    for cls, table, name, prefix, active in rates:
        if not active or table is INVALID:
            continue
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

    Both must divide :data:`~atm_dnf.profiles.JSBSIM_HZ`; they need not divide
    each other (the model counts autopilot frames from the reset, whatever the steps).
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
                    key_of(SCENARIO_SCHEMA, AgentSpec, agent, name, f"agents[{i}]"),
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


def _check_aircraft(agents: list[Any], problems: Problems) -> None:
    """Every named profile exists as ``aircraft_dir()/<name>.toml`` and is valid.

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
        if name in loaded:
            continue
        loaded.add(name)
        try:
            load_profile(path)
        except InputError as err:
            for line in err.problems:
                problems.add(key, f'a valid profile "{name}"', line)


def _check_autopilot_backend(sim: Any, agents: list[Any], problems: Problems) -> None:
    """``autopilot_backend = "jsbsim"`` cannot fly a profile that asks for position feedback
    (the JSBSim-system autopilot has none; the Python backend has)."""
    if (
        _get(SimulationSettings, sim, "model") != "jsbsim"
        or _get(SimulationSettings, sim, "autopilot_backend") != "jsbsim"
    ):
        return
    folder = aircraft_dir()
    for i, agent in enumerate(agents):
        name = _get(AgentSpec, agent, "aircraft")
        path = folder / f"{name}.toml"
        if name in (INVALID, None) or not _AIRCRAFT_NAME.fullmatch(name) or not path.is_file():
            continue  # reported by _check_aircraft
        try:
            feedback = load_profile(path).gains.position_feedback
        except InputError:
            continue  # reported by _check_aircraft
        if feedback:
            problems.add(
                "simulation.autopilot_backend",
                f'"python" (agents[{i}] flies "{name}", whose profile asks for position '
                "feedback, which the JSBSim-system autopilot does not implement)",
                show("jsbsim"),
            )
            return


def _check_surveillance(surv: Any, agents: list[Any], problems: Problems) -> None:
    """Signing needs a passphrase; intruders: a real target, their own fields, no UDP."""
    mavlink = _get(SurveillanceSettings, surv, "kind") == "mavlink"
    if mavlink and _get(SurveillanceSettings, surv, "signing") is True:
        passphrase = _get(SurveillanceSettings, surv, "key_passphrase")
        if passphrase is not INVALID and not passphrase.strip():
            problems.add(
                "surveillance.key_passphrase",
                "a non-empty passphrase (required by signing = true)",
                show(passphrase) if given(surv, "key_passphrase") else "nothing",
            )
    intruders = _get(SurveillanceSettings, surv, "intruders")
    if intruders is INVALID:
        return
    if mavlink and intruders and _get(SurveillanceSettings, surv, "transport") == "udp":
        problems.add(
            "surveillance.intruders",
            'no intruders with transport = "udp" (the UDP transport flies the fleet only; '
            'use "memory")',
            f"{len(intruders)} intruder(s)",
        )
    ids: list[str] = []
    for agent in agents:
        ident = _get(AgentSpec, agent, "id")
        if ident is not INVALID and ident not in ids:
            ids.append(ident)
    for i, item in enumerate(intruders):
        kind = _get(IntruderSpec, item, "kind")
        if item is INVALID or kind is INVALID:
            continue
        prefix = f"surveillance.intruders[{i}]"
        for name in ALL_INTRUDER_FIELDS:
            if name in INTRUDER_FIELDS[kind]:
                continue
            if not _set_apart_from_default(IntruderSpec, item, name):
                continue
            users = [k for k, names in INTRUDER_FIELDS.items() if name in names]
            problems.add(
                key_of(SCENARIO_SCHEMA, IntruderSpec, item, name, prefix),
                f'no {name} for kind = "{kind}" (only kind = "{users[0]}" uses it)',
                show(item[name]),
            )
        if kind != "false_position":
            continue
        target = _get(IntruderSpec, item, "target")
        if target is not INVALID and target not in ids:
            problems.add(
                f"{prefix}.target",
                'an agent id (required by kind = "false_position"; one of ' + ", ".join(ids) + ")",
                "nothing" if target is None else show(target),
            )


def _check_mavlink_ids(surv: Any, agents: Any, problems: Problems) -> None:
    """MAVLink: at most MAVLINK_MAX_FLEET aircraft, ghost ids outside the fleet's 1..N."""
    if agents is INVALID or _get(SurveillanceSettings, surv, "kind") != "mavlink":
        return
    n = len(agents)
    if n > MAVLINK_MAX_FLEET:
        problems.add(
            "agents",
            f'at most {MAVLINK_MAX_FLEET} aircraft with surveillance.kind = "mavlink" '
            f"(aircraft k has MAVLink system id k + 1; ids {MAVLINK_MAX_FLEET + 1}..255 "
            "are left to other transmitters)",
            f"{n} aircraft",
        )
    intruders = _get(SurveillanceSettings, surv, "intruders")
    if intruders is INVALID:
        return
    for i, item in enumerate(intruders):
        if _get(IntruderSpec, item, "kind") != "ghost":
            continue
        system_id = _get(IntruderSpec, item, "system_id")
        if system_id is not INVALID and 1 <= system_id <= n:
            problems.add(
                f"surveillance.intruders[{i}].system_id",
                f"a system id outside the fleet's 1..{n} (aircraft k has system id k + 1)",
                _shown(item, "system_id", system_id),
            )


def _check_memory(sim: Any, surv: Any, agents: Any, problems: Problems) -> None:
    """The run's log must fit in MEMORY_FRACTION of the memory available now."""
    values = [
        _get(SimulationSettings, sim, name) for name in ("duration_s", "physics_hz", "log_hz")
    ]
    model = _get(SimulationSettings, sim, "model")
    kind = _get(SurveillanceSettings, surv, "kind")
    if INVALID in (*values, model, kind) or agents is INVALID or not agents:
        return
    duration_s, physics_hz, log_hz = values
    intruders = _get(SurveillanceSettings, surv, "intruders")
    mavlink = kind == "mavlink"
    size = estimate_run_bytes(
        duration_s=duration_s,
        physics_hz=physics_hz,
        log_hz=min(log_hz, physics_hz),
        n_agents=len(agents),
        jsbsim=model == "jsbsim",
        broadcast_hz=_get(SurveillanceSettings, surv, "rate_hz") if mavlink else None,
        n_intruders=len(intruders) if mavlink and intruders is not INVALID else 0,
    )
    available = available_memory_bytes()
    if available is None or size.total_bytes <= MEMORY_FRACTION * available:
        return
    problems.add(
        "simulation.duration_s",
        f"a run whose log fits in {MEMORY_FRACTION:g} of the memory available "
        f"({gib(MEMORY_FRACTION * available)} of {gib(available)}; estimated "
        f"{gib(size.total_bytes)} for {size.log_samples:.3g} log samples x "
        f"{size.n_agents} aircraft: shorten duration_s or lower log_hz)",
        _shown(sim, "duration_s", duration_s),
    )


def _set_apart_from_default(cls: type, parsed: Any, name: str) -> bool:
    """The file gave ``name`` a valid value that differs from the default."""
    if not given(parsed, name) or parsed[name] is INVALID:
        return False
    value = parsed[name]
    if isinstance(value, list):  # an array of tables
        return bool(value)
    if isinstance(value, dict):  # a sub-table
        return True
    return bool(value != field_default(cls, name))


def _check_ignored(parsed: Any, agents: list[Any], problems: Problems) -> None:
    """Warn about every setting that the chosen kinds never read (see applicability)."""
    settings = {name: _get(Scenario, parsed, name) for name in _TABLES}  # name -> Parsed
    tables: list[tuple[type, Any, str]] = [
        (cls, settings[name], name) for name, cls in _TABLES.items()
    ]
    tables += [(AgentSpec, agent, f"agents[{i}]") for i, agent in enumerate(agents)]
    for cls, table, prefix in tables:
        if table is INVALID:
            continue
        for (owner, name), alternatives in USED_ONLY_WITH.items():
            if owner is not cls or not _set_apart_from_default(cls, table, name):
                continue
            holds = [
                all(_value(settings, s.table, s.key) in s.values for s in alt)
                for alt in alternatives
            ]
            if any(holds) or any(_unknown(settings, alt) for alt in alternatives):
                continue
            need = " or ".join(" and ".join(s.describe() for s in alt) for alt in alternatives)
            problems.warn(
                key_of(SCENARIO_SCHEMA, cls, table, name, prefix),
                f"ignored: read only with {need}; got {show(table[name])}",
            )


def _value(settings: dict[str, Any], table: str, key: str) -> Any:
    return _get(_TABLES[table], settings[table], key)


def _unknown(settings: dict[str, Any], alternative: tuple[Any, ...]) -> bool:
    """A condition that cannot be decided because a setting it reads was invalid."""
    return any(_value(settings, s.table, s.key) is INVALID for s in alternative)
