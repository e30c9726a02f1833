"""The rules of the scenario format (``schema_version = 1``) beyond its type hints.

One :class:`~atm_dnf.validation.tables.Schema` for the dataclasses of
:mod:`atm_dnf.scenario.model`: bounds and choices of every field
(:data:`RULES`), the fields a file may leave out although they have no
default (:data:`FALLBACKS`). Read by the loader (one key at a time) and by
:mod:`atm_dnf.scenario.consistency` (rules relating several keys).
"""

from __future__ import annotations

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
from atm_dnf.validation.rules import Rule
from atm_dnf.validation.tables import Schema

SCHEMA_VERSION = 1
"""The scenario format version this atm-dnf reads and writes."""


def _enum(*choices: str) -> Rule:
    return Rule(choices=choices)


_POSITIVE = Rule(low=0, low_open=True)
_NONNEGATIVE = Rule(low=0)
_PROBABILITY = Rule(low=0, high=1, probability=True)

RULES: dict[type, dict[str, Rule]] = {
    Scenario: {
        "schema_version": Rule(required=True),
        "name": Rule(required=True, nonempty=True),
    },
    World: {
        "radius_m": Rule(low=0, low_open=True, required=True),
        "origin_lat_deg": Rule(low=-90, high=90),
        "origin_lon_deg": Rule(low=-180, high=180),
    },
    SimulationSettings: {
        "model": _enum("kinematic", "jsbsim"),
        "speed_policy": _enum("paper", "flyable"),
        "duration_s": _POSITIVE,
        "physics_hz": _POSITIVE,
        "planner_hz": _POSITIVE,
        "log_hz": _POSITIVE,
        "autopilot_hz": _POSITIVE,
        "seed": _NONNEGATIVE,
        "after_capture": _enum("leave", "continue"),
        "arrival_radius_m": _POSITIVE,
        "arrival_angle_deg": Rule(low=0, low_open=True, high=180),
        "autopilot_backend": _enum("jsbsim", "python"),
    },
    PlannerParams: {
        "resolver": _enum("dnf", "none", "mvp"),
        "collision_form": _enum("product", "relations"),
        "k": _POSITIVE,
        "eps_nh": _POSITIVE,
        "X": _POSITIVE,
        "Y": _POSITIVE,
        "k_u": _POSITIVE,
        "k_z": _POSITIVE,
        "k_phi": _POSITIVE,
        "eps": _POSITIVE,
        "sensing_radius_m": _POSITIVE,
        "relation_lambda": _POSITIVE,
        "relation_h": _POSITIVE,
        "max_relation_neighbours": Rule(low=1),
        "f_form": _enum("cubic", "quintic"),
        "workspace_form": _enum("paper", "smooth"),
        "u_bound": _POSITIVE,
        "capture_radius_m": _POSITIVE,
        "capture_heading_deg": Rule(low=0, low_open=True, high=180),
        "cruise_speed": _POSITIVE,
        "approach_gain_hz": _POSITIVE,
        "mvp_lookahead_s": _POSITIVE,
        "mvp_resolution_factor": _POSITIVE,
        "mvp_rpz_m": _POSITIVE,
        "mvp_hpz_m": _POSITIVE,
    },
    SurveillanceSettings: {
        "kind": _enum("ideal", "mavlink"),
        "message": _enum("ADSB_VEHICLE", "GLOBAL_POSITION_INT"),
        "rate_hz": _POSITIVE,
        "latency_s": _NONNEGATIVE,
        "jitter_s": _NONNEGATIVE,
        "drop_prob": _PROBABILITY,
        "position_noise_m": _NONNEGATIVE,
        "velocity_noise_mps": _NONNEGATIVE,
        "range_m": Rule(low=0, low_open=True, allow_inf=True),
        "max_age_s": _POSITIVE,
        "transport": _enum("memory", "udp"),
    },
    BurstLoss: {
        "p_good_to_bad": _PROBABILITY,
        "p_bad_to_good": _PROBABILITY,
        "drop_prob_bad": _PROBABILITY,
    },
    IntruderSpec: {
        "kind": Rule(choices=("ghost", "false_position"), required=True),
        "system_id": Rule(low=1, high=255),
        "target": Rule(nonempty=True),
        "start_s": _NONNEGATIVE,
        "rate_hz": _POSITIVE,
    },
    AgentSpec: {
        "id": Rule(required=True, nonempty=True),
        "radius_m": Rule(low=0, low_open=True, required=True),
        "position_m": Rule(required=True),
        "goal_m": Rule(required=True),
        "aircraft": Rule(nonempty=True),
        "speed_mps": _NONNEGATIVE,
    },
}
"""Constraints beyond the type hints of the dataclasses, by class and field."""

FALLBACKS: dict[tuple[type, str], object] = {
    (AgentSpec, "attitude_rad"): (0.0, 0.0, 0.0),
    (AgentSpec, "goal_attitude_rad"): (0.0, 0.0),
    (Scenario, "world"): {},
    (Scenario, "simulation"): {},
    (Scenario, "planner"): {},
    (Scenario, "surveillance"): {},
}
"""Values of dataclass fields without a default that a file may leave out."""


SCENARIO_SCHEMA = Schema(
    rules=RULES,
    fallbacks=FALLBACKS,
    skipped=frozenset({(Scenario, "source")}),
)
"""The scenario format, as :mod:`atm_dnf.validation.tables` reads it."""
