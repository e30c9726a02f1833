"""Synthetic paper-world scenarios of any size for the benchmarks (seeded)."""

from __future__ import annotations

import numpy as np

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
