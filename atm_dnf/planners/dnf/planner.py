"""The decentralised DNF planner: Observation in, Commands out.

Each agent's command is a function of its own row of the Observation only:
its own state, its own goal and the neighbour tracks it received. The batch
axis is only for speed (numpy over agents, never a reduction across them).

Speed policies:

* ``paper``: the raw law (3a); u may be negative (reversing) and tends to 0
  at the goal. Kinematic model only.
* ``flyable``: forward flight only. The references follow the descent
  direction of Phi (sgn(p_i) fixed to -1) and u is clamped to the agent's
  speed envelope [min_speed, max_speed] (a negative raw u becomes the minimum
  speed). Rate and angle limits are applied by the flight model's envelope
  clipping; capture at the goal by :mod:`atm_dnf.run.capture`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.planners.dnf.control import ControlGains, NormalisedInputs, dnf_commands, unit_vectors
from atm_dnf.planners.dnf.potential import PotentialParams
from atm_dnf.planners.observation import Observation, PlanOutput
from atm_dnf.scenario.model import PlannerParams, Scenario


@dataclass(frozen=True)
class DNFPlanner:
    """DNF planner for any number of agents sharing one parameter set.

    Parameters
    ----------
    potential : PotentialParams
        Dimensionless potential parameters (sensing radius already normalised).
    gains : ControlGains
    world_radius_m : float
        Workspace radius [m]: positions are divided by it, speeds multiplied.
    speed_policy : str
        ``"paper"`` or ``"flyable"``.
    """

    potential: PotentialParams
    gains: ControlGains
    world_radius_m: float
    speed_policy: str = "paper"

    @staticmethod
    def from_params(params: PlannerParams, world_radius_m: float, speed_policy: str) -> DNFPlanner:
        """Build from the scenario's ``[planner]`` table."""
        sensing = (
            None if params.sensing_radius_m is None else params.sensing_radius_m / world_radius_m
        )
        potential = PotentialParams(
            k=params.k,
            eps_nh=params.eps_nh,
            X=params.X,
            Y=params.Y,
            collision_form=params.collision_form,
            relation_lambda=params.relation_lambda,
            relation_h=params.relation_h,
            max_relation_neighbours=params.max_relation_neighbours,
            sensing_radius=sensing,
            f_form=params.f_form,
            workspace_form=params.workspace_form,
        )
        gains = ControlGains(
            k_u=params.k_u,
            k_z=params.k_z,
            k_phi=tuple(params.k_phi),  # type: ignore[arg-type]
            eps=params.eps,
            u_bound=params.u_bound,
        )
        return DNFPlanner(potential, gains, world_radius_m, speed_policy)

    @staticmethod
    def from_scenario(scenario: Scenario) -> DNFPlanner:
        """Build from a scenario."""
        return DNFPlanner.from_params(
            scenario.planner, scenario.world.radius_m, scenario.simulation.speed_policy
        )

    def normalise(self, obs: Observation) -> NormalisedInputs:
        """Observation in workspace-radius units."""
        scale = 1.0 / self.world_radius_m
        nbr_angles = obs.nbr_orientation_rad
        v_nbr = (
            obs.nbr_speed_mps[:, :, None]
            * unit_vectors(nbr_angles[:, :, 1], nbr_angles[:, :, 2])[0]
        )
        if scale == 1.0:  # x * 1.0 is x
            return NormalisedInputs(
                obs.position_m,
                obs.radius_m,
                obs.orientation_rad,
                obs.goal_m,
                obs.goal_attitude_rad,
                obs.nbr_position_m,
                obs.nbr_radius_m,
                v_nbr,
                obs.nbr_valid,
            )
        return NormalisedInputs(
            q=obs.position_m * scale,
            r=obs.radius_m * scale,
            angles=obs.orientation_rad,
            q_goal=obs.goal_m * scale,
            goal_angles=obs.goal_attitude_rad,
            q_nbr=obs.nbr_position_m * scale,
            r_nbr=obs.nbr_radius_m * scale,
            v_nbr=v_nbr * scale,
            valid=obs.nbr_valid,
        )

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands of every agent in ``obs`` (row i from row i only).

        Returns
        -------
        PlanOutput
            ``u_mps`` (M,) [m/s], ``omega_radps`` (M, 3) [rad/s], Phi_i,
            V_i and the guard flags.
        """
        forward_only = self.speed_policy == "flyable"
        bounds = None
        if forward_only:
            lo = np.where(np.isfinite(obs.min_speed_mps), obs.min_speed_mps, 0.0)
            hi = np.where(np.isfinite(obs.max_speed_mps), obs.max_speed_mps, np.inf)
            bounds = (lo / self.world_radius_m, hi / self.world_radius_m)
        out = dnf_commands(
            self.normalise(obs),
            self.potential,
            self.gains,
            forward_only=forward_only,
            speed_bounds=bounds,
        )
        u = out.u * self.world_radius_m
        if bounds is not None:
            u = np.clip(u, lo, hi)
        return PlanOutput(
            u_mps=u,
            omega_radps=out.omega,
            phi=out.phi,
            lyapunov_terms=out.lyapunov_terms,
            guard_active=out.guard_active,
        )
