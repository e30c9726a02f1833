"""The aircraft profile of every agent of a scenario (scenario layer over :mod:`atm_dnf.profiles`).

Used by the run layer (envelopes of the flyable policy) and the JSBSim model
(profiles to fly). A scenario from :func:`atm_dnf.scenario.loader.load_scenario`
has already been checked for missing or invalid profiles; scenarios built in
code are checked here again, with the same problem lines.
"""

from __future__ import annotations

from atm_dnf.errors import InputError
from atm_dnf.profiles import AircraftProfile, envelope_of_profiles, load_profile
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import Envelope
from atm_dnf.validation.problems import Problems

__all__ = ["envelope_for_agents", "profiles_for_agents"]


def profiles_for_agents(scenario: Scenario) -> list[AircraftProfile]:
    """The profile of every agent, in agent order (each file read once).

    Raises
    ------
    InputError
        If an agent names no aircraft or its profile is invalid.
    """
    cache: dict[str, AircraftProfile] = {}
    source = scenario.source if scenario.source is not None else scenario.name
    problems = Problems(str(source))
    profiles: list[AircraftProfile] = []
    for i, agent in enumerate(scenario.agents):
        if agent.aircraft is None:
            problems.add(f"agents[{i}].aircraft", "an aircraft profile name", "nothing")
            continue
        if agent.aircraft not in cache:
            try:
                cache[agent.aircraft] = load_profile(agent.aircraft)
            except InputError as err:
                problems.extend(err.problems)
                continue
        profiles.append(cache[agent.aircraft])
    problems.raise_if_any()
    return profiles


def envelope_for_agents(scenario: Scenario) -> Envelope:
    """The :class:`~atm_dnf.state.Envelope` of every agent, one row per agent.

    Raises
    ------
    InputError
        If an agent names no aircraft or its profile is invalid.
    """
    return envelope_of_profiles(profiles_for_agents(scenario))
