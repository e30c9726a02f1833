"""Like for like: what the resolvers of a study fly, and which of it differs between them.

A resolver comparison is fair only if every resolver flies the same aircraft: the
same flight model, speed envelope, turn-rate and climb limits, surveillance and
duration. :func:`flight_setup` names these for one resolved scenario;
:func:`like_for_like` groups a study's runs by encounter (every label but the
resolver) and reports, for the whole study, which items differ between the
resolvers of one encounter. The batch engine writes the report into
``batch_plan.json`` under ``"like_for_like"``.

``paper_mode`` is true when some run flies the paper's speed law (no envelope:
the DNF's speed is bounded only by the guard ``u_bound``, while the baselines
fly their nominal speed), i.e. the comparison is not between aircraft.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from atm_dnf.scenario.model import Scenario

RESOLVER_KEY = "planner.resolver"
ITEMS = (
    "flight_model",
    "speed_policy",
    "aircraft",
    "speed_envelope",
    "turn_rate_and_climb_limits",
    "surveillance",
    "duration_s",
    "rates_hz",
)
"""What every resolver of one encounter must share (the keys of :func:`flight_setup`)."""


def _envelope_tables(scenario: Scenario) -> tuple[Any, Any]:
    """(speed limits, turn/climb limits) per aircraft as plain lists; paper policy: the guard."""
    if scenario.simulation.speed_policy != "flyable":
        bound = f"paper mode: |u| <= u_bound = {scenario.planner.u_bound} world radii/s"
        return bound, "paper mode: no rate limits"
    from atm_dnf.run.factory import make_envelope

    env = make_envelope(scenario)
    assert env is not None  # flyable always has one
    speed = {
        name: np.asarray(getattr(env, name), dtype=float).round(12).tolist()
        for name in ("min_speed_mps", "cruise_speed_mps", "max_speed_mps", "max_accel_mps2")
    }
    limits = {
        name: np.asarray(getattr(env, name), dtype=float).round(12).tolist()
        for name in (
            "max_bank_rad",
            "max_climb_rad",
            "max_descent_rad",
            "max_turn_rate_radps",
            "max_elevation_rate_radps",
        )
    }
    return speed, limits


def flight_setup(scenario: Scenario) -> dict[str, Any]:
    """The items of :data:`ITEMS` for one resolved scenario, as JSON-able values."""
    sim = scenario.simulation
    speed, limits = _envelope_tables(scenario)
    surveillance = json.loads(json.dumps(dataclasses.asdict(scenario.surveillance), default=str))
    return {
        "flight_model": sim.model,
        "speed_policy": sim.speed_policy,
        "aircraft": [a.aircraft for a in scenario.agents],
        "speed_envelope": speed,
        "turn_rate_and_climb_limits": limits,
        "surveillance": surveillance,
        "duration_s": sim.duration_s,
        "rates_hz": [sim.physics_hz, sim.planner_hz, sim.autopilot_hz],
    }


def _encounter_key(labels: Mapping[str, Any]) -> str:
    return json.dumps({k: v for k, v in labels.items() if k != RESOLVER_KEY}, sort_keys=True)


def like_for_like(runs: Iterable[Any]) -> dict[str, Any]:
    """The like-for-like report of a study's runs (objects with ``scenario`` and ``labels``).

    Returns
    -------
    dict
        ``compared_by`` (the resolver key), ``resolvers`` (sorted), ``encounters``
        (groups with more than one resolver), ``same`` (items shared by every
        resolver of every encounter), ``differ`` (item -> number of encounters
        where it differs, with one example: resolver -> value) and ``paper_mode``.
    """
    groups: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    resolvers: set[str] = set()
    paper_mode = False
    for run in runs:
        resolver = str(run.scenario.planner.resolver)
        resolvers.add(resolver)
        setup = flight_setup(run.scenario)
        paper_mode |= setup["speed_policy"] != "flyable"
        groups.setdefault(_encounter_key(run.labels), []).append((resolver, setup))
    differ: dict[str, dict[str, Any]] = {}
    compared = 0
    for members in groups.values():
        if len({r for r, _ in members}) < 2:
            continue
        compared += 1
        for item in ITEMS:
            values = {json.dumps(s[item], sort_keys=True) for _, s in members}
            if len(values) > 1:
                entry = differ.setdefault(item, {"encounters": 0, "example": {}})
                entry["encounters"] += 1
                if not entry["example"]:
                    entry["example"] = {r: s[item] for r, s in members}
    return {
        "compared_by": RESOLVER_KEY,
        "resolvers": sorted(resolvers),
        "encounters": compared,
        "same": [item for item in ITEMS if item not in differ],
        "differ": differ,
        "paper_mode": paper_mode,
    }
