"""Dotted-key overrides of a scenario (``"planner.k" = 4``), validated by the loader.

A study sets scenario keys by dotted paths into the scenario's TOML table:
``section.key`` for ``[world]``, ``[simulation]``, ``[planner]``,
``[surveillance]`` (and ``surveillance.burst.KEY``), ``agents.KEY`` for
every agent, ``agents[i].KEY`` for one agent. The overridden table goes
through :func:`atm_dnf.scenario.loader.parse_scenario`, so an override is
checked exactly like a value written in a scenario file.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Any

from atm_dnf.scenario.loader import parse_scenario
from atm_dnf.scenario.model import (
    AgentSpec,
    BurstLoss,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.scenario.schema import SCENARIO_SCHEMA
from atm_dnf.scenario.writer import scenario_table
from atm_dnf.validation.problems import Problems
from atm_dnf.validation.tables import toml_keys

SECTIONS: Mapping[str, type] = {
    "world": World,
    "simulation": SimulationSettings,
    "planner": PlannerParams,
    "surveillance": SurveillanceSettings,
    "surveillance.burst": BurstLoss,
    "agents": AgentSpec,
}
_AGENT_KEY = re.compile(r"^agents(?:\[(\d+)\])?\.(\w+)$")


def key_problem(key: str) -> str | None:
    """Why ``key`` is not a scenario key path (None when it is one)."""
    match = _AGENT_KEY.match(key)
    if match:
        section, name = "agents", match.group(2)
    else:
        section, _, name = key.rpartition(".")
    if section not in SECTIONS:
        return (
            "a dotted scenario key (world.KEY, simulation.KEY, planner.KEY, surveillance.KEY, "
            "surveillance.burst.KEY, agents.KEY, agents[i].KEY)"
        )
    keys = toml_keys(SCENARIO_SCHEMA, SECTIONS[section])
    if name not in keys:
        return f"a key of [{section}] (one of {', '.join(keys)})"
    return None


def _set(table: dict[str, Any], name: str, value: Any) -> None:
    """Set ``name`` in one table, dropping its ``_deg`` / ``_rad`` twin."""
    for a, b in (("_deg", "_rad"), ("_rad", "_deg")):
        if name.endswith(a):
            table.pop(name[: -len(a)] + b, None)
    table[name] = value


def apply_to_table(table: dict[str, Any], key: str, value: Any) -> None:
    """Set dotted ``key`` to ``value`` in a scenario table (in place); keys already checked."""
    match = _AGENT_KEY.match(key)
    if match:
        agents = table.get("agents", [])
        index, name = match.group(1), match.group(2)
        if index is not None and int(index) >= len(agents):
            raise IndexError(f"expected an agent index below {len(agents)}, got {index}")
        targets = agents if index is None else agents[int(index) : int(index) + 1]
        for agent in targets:
            _set(agent, name, copy.deepcopy(value))
        return
    *path, name = key.split(".")
    node = table
    for part in path:
        child = node.get(part)
        if not isinstance(child, dict):
            child = {}
            node[part] = child
        node = child
    _set(node, name, copy.deepcopy(value))


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any], source: str) -> Scenario:
    """``scenario`` with every dotted override applied, validated by the loader.

    Raises
    ------
    InputError
        One line per problem, named after ``source``.
    """
    if not overrides:
        return scenario
    table = scenario_table(scenario)
    problems = Problems(source)
    for key, value in overrides.items():
        try:
            apply_to_table(table, key, value)
        except IndexError as err:
            problems.extend([f"{source}: {key}: {err} ({scenario.name})"])
    problems.raise_if_any()
    return parse_scenario(table, source)
