"""Synthetic paper-world scenarios of any size for the benchmarks (seeded)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)


def sphere_swap(
    n_agents: int, *, seed: int = 0, duration_s: float = 0.2, hz: int = 1000
) -> Scenario:
    """N agents near a sphere of radius 0.8, each heading for the antipode (product form).

    The protected radius shrinks with N so that the agents fit: 0.3 / sqrt(N), capped at 0.05.
    """
    rng = np.random.default_rng(seed)
    radius = min(0.05, 0.3 / np.sqrt(n_agents))
    # Fibonacci sphere, jittered
    k = np.arange(n_agents) + 0.5
    polar = np.arccos(1 - 2 * k / n_agents)
    azimuth = np.pi * (1 + 5**0.5) * k
    pts = 0.8 * np.column_stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    )
    pts += rng.normal(scale=0.2 * radius, size=pts.shape)
    agents = []
    for i, p in enumerate(pts):
        goal = -p * 0.95
        d = goal - p
        el = float(np.arctan2(-d[2], np.hypot(d[0], d[1])))
        az = float(np.arctan2(d[1], d[0]))
        agents.append(
            AgentSpec(f"S{i}", radius, tuple(p), (0.0, el, az), tuple(goal), (el, az))  # type: ignore[arg-type]
        )
    return Scenario(
        name=f"sphere_{n_agents}",
        world=World(1.0),
        simulation=SimulationSettings(
            duration_s=duration_s, physics_hz=hz, planner_hz=hz, log_hz=50
        ),
        planner=PlannerParams(collision_form="product"),
        surveillance=SurveillanceSettings(),
        agents=tuple(agents),
    )


def constant_density_sphere(
    n_agents: int,
    *,
    spacing_m: float = 1000.0,
    sensing_radius_m: float = 3000.0,
    radius_m: float = 100.0,
    duration_s: float = 2.0,
    hz: int = 10,
    seed: int = 0,
) -> Scenario:
    """N c172p on a sphere, each heading for the antipode, at a constant traffic density.

    The sphere's radius grows as sqrt(N) so that each aircraft has the same share
    ``spacing_m^2`` of its area, hence about the same number of neighbours within
    ``sensing_radius_m`` (about pi (d_s / spacing)^2 = 28 with the defaults) at any N.
    Flyable policy (speeds and rates within the c172p envelope), kinematic model,
    product form with the sensing radius; the workspace is the sphere's radius / 0.8.
    """
    rng = np.random.default_rng(seed)
    shell = spacing_m * np.sqrt(n_agents / (4.0 * np.pi))
    k = np.arange(n_agents) + 0.5
    polar = np.arccos(1 - 2 * k / n_agents)
    azimuth = np.pi * (1 + 5**0.5) * k
    pts = shell * np.column_stack(
        [np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)]
    )
    pts += rng.normal(scale=0.05 * spacing_m, size=pts.shape)
    agents = []
    for i, p in enumerate(pts):
        goal = -p * 0.95
        d = goal - p
        el = float(np.clip(np.arctan2(-d[2], np.hypot(d[0], d[1])), -0.15, 0.15))
        az = float(np.arctan2(d[1], d[0]))
        agents.append(
            AgentSpec(f"S{i}", radius_m, tuple(p), (0.0, el, az), tuple(goal), (0.0, az), "c172p")  # type: ignore[arg-type]
        )
    return Scenario(
        name=f"density_sphere_{n_agents}",
        world=World(shell / 0.8),
        simulation=SimulationSettings(
            speed_policy="flyable", duration_s=duration_s, physics_hz=hz, planner_hz=hz, log_hz=hz
        ),
        planner=PlannerParams(collision_form="product", sensing_radius_m=sensing_radius_m),
        surveillance=SurveillanceSettings(),
        agents=tuple(agents),
    )


MCRE_HALF_WIDTH_M = 111_195.0
"""Half the side of BlueSky's headless MCRE area: its reference area is the box
lat, lon in [-1, 1] deg (``bluesky/refdata.py``), 1 deg = 111.195 km at the equator."""

MCRE_ALT_M = (2000 * 0.3048, 39000 * 0.3048)
"""MCRE's altitude range: ``randint(2000, 39000) * ft`` (``bluesky/traffic/traffic.py``)."""


def mcre_airspace(
    n_agents: int,
    *,
    resolver: str = "dnf",
    duration_s: float = 60.0,
    radius_m: float = 926.0,
    sensing_radius_m: float | None = 18_520.0,
    min_leg_m: float = 120_000.0,
    seed: int = 0,
) -> Scenario:
    """N 737s in BlueSky's MCRE volume (the same traffic density), flyable policy, 20 Hz / 1 Hz.

    Starts are uniform in the MCRE box (222.4 km x 222.4 km, 2,000-39,000 ft),
    redrawn until no two lie within 2 clearances; each goal is a uniform point
    of the same box at the start's altitude (level cruise, as MCRE's aircraft
    hold their altitude) at least ``min_leg_m`` away, goals also 2 clearances
    apart; each aircraft starts heading for its goal at the 737's cruise speed
    (230 m/s; MCRE draws 250-450 kt = 129-232 m/s). The workspace is the
    sphere of 1.25 x the box's half-diagonal about its centre. Protected radius
    ``radius_m`` (0.5 NM: 1 NM clearance, a sphere between BlueSky's 5 NM
    horizontal and 1,000 ft vertical zone) and the DNF's sensing radius
    (10 NM = 10 clearances). ``resolver = "mvp"`` gives the MVP baseline with
    BlueSky's zone (5 NM, +-1,000 ft, look-ahead 300 s, factor 1.01), which
    sees every track, as BlueSky's detection does.
    """
    rng = np.random.default_rng(seed)
    low, high = MCRE_ALT_M
    centre_alt = 0.5 * (low + high)
    clearance = 2.0 * radius_m
    w = MCRE_HALF_WIDTH_M

    def spread(points: np.ndarray, redraw: Callable[[int], np.ndarray]) -> np.ndarray:
        for _ in range(100):
            close = cKDTree(points).query_pairs(2.0 * clearance, output_type="ndarray")
            if len(close) == 0:
                return points
            again = np.unique(close[:, 1])
            points[again] = redraw(len(again))
        raise RuntimeError(f"mcre_airspace: {n_agents} aircraft do not fit 2 clearances apart")

    def draw_starts(m: int) -> np.ndarray:
        return np.column_stack(
            [
                rng.uniform(-w, w, m),
                rng.uniform(-w, w, m),
                -(rng.uniform(low, high, m) - centre_alt),
            ]
        )

    starts = spread(draw_starts(n_agents), draw_starts)
    goals = np.empty_like(starts)
    for i, p in enumerate(starts):
        while True:
            g = np.array([rng.uniform(-w, w), rng.uniform(-w, w), p[2]])
            if np.linalg.norm(g - p) >= min_leg_m:
                goals[i] = g
                break
    for _ in range(100):
        close = cKDTree(goals).query_pairs(2.0 * clearance, output_type="ndarray")
        if len(close) == 0:
            break
        for j in np.unique(close[:, 1]):
            goals[j, :2] = np.clip(goals[j, :2] + rng.normal(scale=clearance, size=2), -w, w)
    agents = []
    for i, (p, g) in enumerate(zip(starts, goals, strict=True)):
        az = float(np.arctan2(g[1] - p[1], g[0] - p[0]))
        agents.append(
            AgentSpec(f"M{i}", radius_m, tuple(p), (0.0, 0.0, az), tuple(g), (0.0, az), "737")  # type: ignore[arg-type]
        )
    if resolver == "mvp":
        planner = PlannerParams(
            resolver="mvp",
            mvp_rpz_m=5 * 1852.0,
            mvp_hpz_m=1000 * 0.3048,
            mvp_lookahead_s=300.0,
            mvp_resolution_factor=1.01,
        )
    else:
        planner = PlannerParams(collision_form="product", sensing_radius_m=sensing_radius_m)
    return Scenario(
        name=f"mcre_airspace_{n_agents}_{resolver}",
        world=World(
            1.25 * np.sqrt(2.0) * w, origin_lat_deg=0.0, origin_lon_deg=0.0, origin_alt_m=centre_alt
        ),
        simulation=SimulationSettings(
            speed_policy="flyable", duration_s=duration_s, physics_hz=20, planner_hz=1, log_hz=1
        ),
        planner=planner,
        surveillance=SurveillanceSettings(),
        agents=tuple(agents),
    )
