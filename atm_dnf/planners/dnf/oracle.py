"""The numpy DNF (the test oracle of the compiled kernels) behind the planner interface.

:class:`OracleDNFPlanner` plans an :class:`~atm_dnf.planners.observation.Observation`
with the vectorised numpy implementation of :mod:`~atm_dnf.planners.dnf.collision`,
:mod:`~atm_dnf.planners.dnf.potential` and :mod:`~atm_dnf.planners.dnf.control`,
after padding the neighbour lists to a dense (M, K) table with a validity mask
(K the longest list). The tests compare it with :class:`DNFPlanner`, and the
planner benchmark times the two side by side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.planners.dnf.control import ControlOutput, NormalisedInputs, dnf_commands
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import Observation, PlanOutput
from atm_dnf.state import BoolArray, FloatArray


def dense_neighbours(obs: Observation) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """The neighbour lists padded to (M, K) slots, K = the longest list.

    Returns
    -------
    position_m : ndarray, shape (M, K, 3)
    velocity_mps : ndarray, shape (M, K, 3)
    radius_m : ndarray, shape (M, K)
    valid : ndarray of bool, shape (M, K)
        False in the padding (whose values are 0).
    """
    m = obs.n_agents
    counts = np.diff(obs.nbr_indptr)
    k = int(counts.max()) if m else 0
    agent = obs.entry_agent()
    slot = np.arange(obs.n_entries) - np.repeat(obs.nbr_indptr[:-1], counts)
    position = np.zeros((m, k, 3))
    velocity = np.zeros((m, k, 3))
    radius = np.zeros((m, k))
    valid = np.zeros((m, k), dtype=bool)
    position[agent, slot] = obs.nbr_position_m
    velocity[agent, slot] = obs.nbr_velocity_mps
    radius[agent, slot] = obs.nbr_radius_m
    valid[agent, slot] = True
    return position, velocity, radius, valid


@dataclass(frozen=True)
class OracleDNFPlanner:
    """The numpy oracle of :class:`DNFPlanner`, with the same parameters and results."""

    planner: DNFPlanner

    @property
    def neighbour_radius_m(self) -> float | None:
        """As the compiled planner's."""
        return self.planner.neighbour_radius_m

    def normalise(self, obs: Observation) -> NormalisedInputs:
        """Observation in workspace-radius units, neighbours as dense slots."""
        scale = 1.0 / self.planner.world_radius_m
        position, velocity, radius, valid = dense_neighbours(obs)
        return NormalisedInputs(
            q=obs.position_m * scale,
            r=obs.radius_m * scale,
            angles=obs.orientation_rad,
            q_goal=obs.goal_m * scale,
            goal_angles=obs.goal_attitude_rad,
            q_nbr=position * scale,
            r_nbr=radius * scale,
            v_nbr=velocity * scale,
            valid=valid,
        )

    def commands(self, obs: Observation) -> tuple[ControlOutput, FloatArray]:
        """The oracle's control output (normalised) and the speed command [m/s]."""
        p = self.planner
        forward_only = p.speed_policy == "flyable"
        bounds = None
        if forward_only:
            lo = np.where(np.isfinite(obs.min_speed_mps), obs.min_speed_mps, 0.0)
            hi = np.where(np.isfinite(obs.max_speed_mps), obs.max_speed_mps, np.inf)
            bounds = (lo / p.world_radius_m, hi / p.world_radius_m)
        out = dnf_commands(
            self.normalise(obs),
            p.potential,
            p.gains,
            forward_only=forward_only,
            speed_bounds=bounds,
        )
        u = out.u * p.world_radius_m
        if forward_only:
            u = np.clip(u, lo, hi)
        return out, u

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands of every agent in ``obs``, from the numpy oracle."""
        out, u = self.commands(obs)
        return PlanOutput(
            u_mps=u,
            omega_radps=out.omega,
            phi=out.phi,
            lyapunov_terms=out.lyapunov_terms,
            guard_active=out.guard_active,
        )
