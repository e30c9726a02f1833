"""Build the pipeline parts a scenario asks for.

The one place that maps scenario settings to implementations, so that the
simulation itself never branches on model or surveillance kind.
"""

from __future__ import annotations

import numpy as np

from atm_dnf.dynamics.base import FlightModel
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.planners.observation import Planner
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import Envelope
from atm_dnf.surveillance.tracks import IdealSurveillance, Surveillance


def agent_radii(scenario: Scenario) -> np.ndarray:
    """Protected radii [m], shape (N,)."""
    return np.array([a.radius_m for a in scenario.agents], dtype=float)


def make_envelope(scenario: Scenario) -> Envelope | None:
    """Envelope of every aircraft for the ``flyable`` policy, else None."""
    if scenario.simulation.speed_policy != "flyable":
        return None
    from atm_dnf.scenario.aircraft import envelope_for_agents

    return envelope_for_agents(scenario)


def make_flight_model(scenario: Scenario) -> FlightModel:
    """The flight model named by ``scenario.simulation.model``."""
    envelope = make_envelope(scenario)
    model = scenario.simulation.model
    if model == "kinematic":
        return KinematicModel(scenario.n_agents, envelope)
    if model == "jsbsim":
        from atm_dnf.dynamics.jsbsim_model import JSBSimModel

        return JSBSimModel.from_scenario(scenario, envelope)
    raise ValueError(f"unknown flight model {model!r}")


def make_surveillance(scenario: Scenario) -> Surveillance:
    """The surveillance named by ``scenario.surveillance.kind``."""
    kind = scenario.surveillance.kind
    if kind == "ideal":
        return IdealSurveillance(agent_radii(scenario))
    if kind == "mavlink":
        from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

        return MavlinkSurveillance.from_scenario(scenario)
    raise ValueError(f"unknown surveillance kind {kind!r}")


def make_planner(scenario: Scenario) -> Planner:
    """The resolver named by ``scenario.planner.resolver``."""
    resolver = scenario.planner.resolver
    if resolver == "dnf":
        from atm_dnf.planners.dnf.planner import DNFPlanner

        return DNFPlanner.from_scenario(scenario)
    if resolver in ("none", "mvp"):
        from atm_dnf.planners.baselines import make_baseline_planner

        return make_baseline_planner(scenario)
    raise ValueError(f"unknown resolver {resolver!r}")
