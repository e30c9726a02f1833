"""An atm-dnf Scenario -> a BlueSky ``.scn`` file that creates the same encounter.

Per agent, all at ``00:00:00.00``:

- ``CRE id,type,lat,lon,hdg,alt,spd``: the type from the agent's profile
  (:data:`atm_dnf.interop.aircraft_types.PROFILE_TO_TYPE`), lat/lon of the
  start (8 decimals, about 1 mm), the true heading at the start (the
  scenario's azimuth converted from the origin's north, 4 decimals), the
  altitude ``origin_alt_m - z`` in feet (2 decimals, 3 mm), the speed as knots
  of calibrated airspeed (3 decimals) whose true airspeed at that altitude in
  BlueSky's ISA is the agent's ``speed_mps`` (or its profile's cruise speed).
- ``DEST id,lat,lon``: the goal position; then ``ALT id,alt``: the goal
  altitude (BlueSky's DEST has altitude 0, and ALT turns VNAV off, so the
  aircraft holds the goal altitude instead of descending to the ground).

Not carried: bank and flight-path angle (BlueSky creates aircraft in level
flight), the goal heading, the planner and surveillance settings. A scenario
whose agents have no aircraft profile (the paper-scale kinematic worlds of
1 m) is refused: a 5 cm aircraft at 1 m/s has no meaning in BlueSky, and
inventing a scale would be a claim the scenario does not make.
"""

from __future__ import annotations

import re

from atm_dnf.errors import InputError
from atm_dnf.geodesy import LocalFrame
from atm_dnf.interop.aircraft_types import type_for_profile
from atm_dnf.interop.bluesky_units import mps_to_kt, tas_to_cas
from atm_dnf.interop.frames import true_heading_deg
from atm_dnf.interop.scn_text import format_time
from atm_dnf.profiles import load_profile
from atm_dnf.scenario.model import Scenario
from atm_dnf.units import m_to_ft

MARKER = "# Written by atm-dnf export"
"""First line of every file this module writes (the CLI overwrites only such files)."""

_CALLSIGN = re.compile(r"^[A-Za-z0-9_\-]+$")


def scenario_to_scn(scenario: Scenario, source: str) -> str:
    """The ``.scn`` text of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario whose agents all name an aircraft profile.
    source : str
        How to name the scenario in messages and in the file's header.

    Raises
    ------
    InputError
        One line if an agent has no aircraft profile or an id BlueSky cannot
        take as a callsign.
    """
    for i, agent in enumerate(scenario.agents):
        if not _CALLSIGN.match(agent.id):
            raise InputError(
                [
                    f"{source}: agents[{i}].id: expected letters, digits, _ or - (a BlueSky "
                    f"callsign), got {agent.id!r}"
                ]
            )
    upper = [a.id.upper() for a in scenario.agents]
    if len(set(upper)) != len(upper):
        raise InputError(
            [
                f"{source}: agents: expected ids distinct in upper case (BlueSky "
                f"callsigns), got {', '.join(a.id for a in scenario.agents)}"
            ]
        )
    w = scenario.world
    frame = LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m)
    t0 = format_time(0.0)
    lines = [
        f"{MARKER} from {source} (scenario {scenario.name!r}).",
        f"# Geodetic origin of its NED frame: {w.origin_lat_deg}, {w.origin_lon_deg}, "
        f"{w.origin_alt_m} m; world radius {w.radius_m} m.",
        "# CRE id,type,lat,lon,hdg (deg true at the aircraft),alt (ft),spd (kts CAS, BlueSky ISA).",
        "# DEST at the goal, then ALT at the goal altitude. Not carried: bank, flight-path angle,",
        "# goal heading, planner and surveillance settings.",
    ]
    for i, agent in enumerate(scenario.agents):
        if agent.aircraft is None:
            raise InputError(
                [
                    f"{source}: agents[{i}].aircraft: expected an aircraft profile for a BlueSky "
                    "export (a paper-scale kinematic scenario has no physical meaning in "
                    "BlueSky), got none"
                ]
            )
        callsign = agent.id.upper()
        lat, lon, alt = (float(v) for v in frame.ned_to_geodetic(agent.position_m))
        heading = round(true_heading_deg(frame, lat, lon, agent.attitude_rad[2]), 4) % 360.0
        speed = agent.speed_mps
        if speed is None:
            speed = load_profile(agent.aircraft).envelope.cruise_speed_mps
        cas_kt = mps_to_kt(tas_to_cas(speed, alt))
        glat, glon, galt = (float(v) for v in frame.ned_to_geodetic(agent.goal_m))
        actype = type_for_profile(agent.aircraft)
        lines += [
            f"{t0}>CRE {callsign} {actype} {lat:.8f} {lon:.8f} {heading:.4f} "
            f"{m_to_ft(alt):.2f} {cas_kt:.3f}",
            f"{t0}>DEST {callsign} {glat:.8f} {glon:.8f}",
            f"{t0}>ALT {callsign} {m_to_ft(galt):.2f}",
        ]
    return "\n".join(lines) + "\n"
