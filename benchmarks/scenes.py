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
