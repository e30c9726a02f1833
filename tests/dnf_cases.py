"""Random DNF configurations shared by the potential and control tests (seeded)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from atm_dnf.planners.dnf.control import ControlGains
from atm_dnf.planners.dnf.potential import PotentialParams
from atm_dnf.scenario.model import PlannerParams
from atm_dnf.state import forward_unit_vector


@dataclass(frozen=True)
class Configuration:
    """M agents with K neighbour slots each, in workspace-radius units."""

    q: np.ndarray
    r: np.ndarray
    q_goal: np.ndarray
    goal_dir: np.ndarray
    q_nbr: np.ndarray
    r_nbr: np.ndarray
    valid: np.ndarray


def random_configurations(
    rng: np.random.Generator, m: int, k: int, spread: float = 0.7
) -> Configuration:
    """M random agents, each with K random neighbours (about 80 % valid)."""
    return Configuration(
        q=rng.uniform(-spread, spread, (m, 3)),
        r=rng.uniform(0.02, 0.08, m),
        q_goal=rng.uniform(-spread, spread, (m, 3)),
        goal_dir=forward_unit_vector(rng.uniform(-0.6, 0.6, m), rng.uniform(-np.pi, np.pi, m)),
        q_nbr=rng.uniform(-spread, spread, (m, k, 3)),
        r_nbr=rng.uniform(0.02, 0.08, (m, k)),
        valid=rng.random((m, k)) > 0.2,
    )


def potential_params(**overrides: object) -> PotentialParams:
    """The scenario defaults of the potential (1-unit world), with ``overrides``."""
    return replace(PotentialParams.from_planner_params(PlannerParams(), 1.0), **overrides)  # type: ignore[arg-type]


def default_gains(**overrides: object) -> ControlGains:
    """The scenario defaults of the control gains, with ``overrides``."""
    return replace(ControlGains.from_planner_params(PlannerParams()), **overrides)  # type: ignore[arg-type]
