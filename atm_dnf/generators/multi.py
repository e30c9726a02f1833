"""Many-aircraft encounters: converging flows, a ring and a sphere with near-antipodal goals.

* ``converging_flows``: ``n_flows`` in-trail streams whose tracks all pass
  through the workspace centre, spread over ``spread_deg``; each aircraft flies
  on past the centre to a goal near the far boundary (goals stay in trail).
* ``ring``: N aircraft evenly spaced on a horizontal circle, each heading for
  the point opposite its start, rotated by a small random angle (so that the
  straight paths nearly, but not exactly, meet at the centre).
* ``sphere``: the same on a sphere (a Fibonacci lattice, randomly rotated).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from atm_dnf.generators.common import CommonParams, GeometryError, Leg, check_legs, velocity
from atm_dnf.state import FloatArray
from atm_dnf.validation.rules import Rule


@dataclass(frozen=True)
class FlowParams:
    """Converging flows.

    Attributes
    ----------
    n_flows : int
        Number of streams (>= 2).
    per_flow : int
        Aircraft per stream (>= 1).
    spread_deg : float
        Angle between the first and the last stream's track [deg].
    heading_deg : float or None
        Track of the middle of the spread [deg]; None = uniform random.
    spacing_m : float or None
        In-trail distance within a stream [m]; None = 3 x clearance.
    stagger_m : float
        Extra distance to the centre of stream k's leader: k x stagger [m]
        (0 = the leaders reach the centre together).
    """

    n_flows: int = 3
    per_flow: int = 2
    spread_deg: float = 90.0
    heading_deg: float | None = None
    spacing_m: float | None = None
    stagger_m: float = 0.0

    RULES: ClassVar[Mapping[str, Rule]] = {
        "n_flows": Rule(low=2),
        "per_flow": Rule(low=1),
        "spread_deg": Rule(low=0, low_open=True, high=360),
        "spacing_m": Rule(low=0, low_open=True),
        "stagger_m": Rule(low=0),
    }
    """Bounds of each field."""


def converging_flows(
    rng: np.random.Generator, params: FlowParams, common: CommonParams
) -> tuple[list[Leg], dict[str, float]]:
    """Legs and geometry record of converging flows."""
    speed = common.nominal_speed_mps()
    rho = common.usable_radius_m()
    spacing = params.spacing_m if params.spacing_m is not None else 6.0 * common.agent_radius_m()
    heading = float(rng.uniform(0.0, 360.0)) if params.heading_deg is None else params.heading_deg
    lead = rho - (params.per_flow - 1) * spacing - (params.n_flows - 1) * params.stagger_m
    if lead <= 0:
        raise GeometryError(
            f"per_flow x spacing_m: expected the streams to fit in {rho:.6g} m, "
            f"they need {rho - lead:.6g} m"
        )
    full_circle = math.isclose(params.spread_deg, 360.0)
    steps = params.n_flows if full_circle else params.n_flows - 1
    legs = []
    for k in range(params.n_flows):
        track = math.radians(
            heading + params.spread_deg * (k / steps - (0.0 if full_circle else 0.5))
        )
        v = velocity(speed, track)
        unit = v / speed
        for j in range(params.per_flow):
            before = lead + k * params.stagger_m + j * spacing
            after = rho - j * spacing
            legs.append(Leg(-unit * before, v, (before + after) / speed))
    geometry = {
        "n_flows": float(params.n_flows),
        "per_flow": float(params.per_flow),
        "spread_deg": params.spread_deg,
        "heading_deg": heading,
        "spacing_m": spacing,
        "stagger_m": params.stagger_m,
    }
    return legs, geometry


@dataclass(frozen=True)
class RingParams:
    """Aircraft on a ring or a sphere, bound for near-antipodal goals.

    Attributes
    ----------
    n_aircraft : int
        Number of aircraft (>= 2).
    radius_fraction : float
        Ring / sphere radius as a fraction of the usable radius, in (0, 1].
    goal_jitter_deg : float
        Each goal is the antipode of the start rotated about the centre by an
        angle drawn uniformly in [0, goal_jitter_deg] [deg].
    max_tries : int
        Draws allowed until the goals are far enough apart.
    """

    n_aircraft: int = 6
    radius_fraction: float = 1.0
    goal_jitter_deg: float = 5.0
    max_tries: int = 200

    RULES: ClassVar[Mapping[str, Rule]] = {
        "n_aircraft": Rule(low=2),
        "radius_fraction": Rule(low=0, low_open=True, high=1),
        "goal_jitter_deg": Rule(low=0, high=90, high_open=True),
        "max_tries": Rule(low=1),
    }
    """Bounds of each field."""


def ring(
    rng: np.random.Generator, params: RingParams, common: CommonParams
) -> tuple[list[Leg], dict[str, float]]:
    """Aircraft evenly spaced on a horizontal circle (random rotation)."""
    radius = params.radius_fraction * common.usable_radius_m()
    offset = rng.uniform(0.0, 2.0 * math.pi)
    angles = offset + 2.0 * math.pi * np.arange(params.n_aircraft) / params.n_aircraft
    starts = radius * np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    return _antipodal_legs(rng, starts, params, common, "ring")


def sphere(
    rng: np.random.Generator, params: RingParams, common: CommonParams
) -> tuple[list[Leg], dict[str, float]]:
    """Aircraft on a Fibonacci lattice of a sphere (random rotation)."""
    radius = params.radius_fraction * common.usable_radius_m()
    n = params.n_aircraft
    k = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / n)
    azimuth = math.pi * (1.0 + math.sqrt(5.0)) * k
    unit = np.stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], axis=1
    )
    starts = radius * unit @ _random_rotation(rng).T
    return _antipodal_legs(rng, starts, params, common, "sphere")


def _antipodal_legs(
    rng: np.random.Generator,
    starts: FloatArray,
    params: RingParams,
    common: CommonParams,
    shape: str,
) -> tuple[list[Leg], dict[str, float]]:
    """Legs from each start to its jittered antipode (redrawn until they fit)."""
    speed = common.nominal_speed_mps()
    # the starts do not depend on the draws: refuse a crowded layout at once
    check_legs([Leg(p.copy(), np.array([speed, 0.0, 0.0]), 0.0) for p in starts], common)
    last = ""
    for _ in range(params.max_tries):
        goals = np.array(
            [_jittered_antipode(rng, p, params.goal_jitter_deg, shape) for p in starts]
        )
        legs = []
        for p, g in zip(starts, goals, strict=True):
            length = float(np.linalg.norm(g - p))
            legs.append(Leg(p.copy(), speed * (g - p) / length, length / speed))
        try:
            check_legs(legs, common)
        except GeometryError as err:
            last = str(err)
            continue
        geometry = {
            "n_aircraft": float(params.n_aircraft),
            "radius_m": float(np.linalg.norm(starts[0])),
            "goal_jitter_deg": params.goal_jitter_deg,
        }
        return legs, geometry
    raise GeometryError(f"no {shape} layout fitted in {params.max_tries} draws ({last})")


def _jittered_antipode(
    rng: np.random.Generator, p: FloatArray, jitter_deg: float, shape: str
) -> FloatArray:
    """``-p`` rotated about the centre by an angle in [0, jitter_deg] (about z for a ring)."""
    angle = math.radians(rng.uniform(0.0, jitter_deg)) * rng.choice((-1.0, 1.0))
    if shape == "ring":
        axis = np.array([0.0, 0.0, 1.0])
    else:
        other = rng.normal(size=3)
        axis = np.cross(p, other)
        axis /= np.linalg.norm(axis)
    return -_rotate(p, axis, angle)


def _rotate(v: FloatArray, axis: FloatArray, angle_rad: float) -> FloatArray:
    """Rodrigues rotation of ``v`` about the unit ``axis``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return v * c + np.cross(axis, v) * s + axis * float(np.dot(axis, v)) * (1.0 - c)


def _random_rotation(rng: np.random.Generator) -> FloatArray:
    """A uniformly random rotation matrix, shape (3, 3) (QR of a Gaussian matrix)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q
