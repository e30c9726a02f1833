"""The decentralised DNF planner: Observation in, Commands out.

Each agent's command is a function of its own row of the Observation only:
its own state, its own goal and the neighbour tracks it received. The work
is done by the compiled kernels of :mod:`atm_dnf.planners.dnf.kernels` (one
loop over the agents, one over each agent's neighbour list);
:class:`~atm_dnf.planners.dnf.oracle.OracleDNFPlanner` runs the same law
through the numpy oracle.

Speed policies:

* ``paper``: the raw law (3a); u may be negative (reversing) and tends to 0
  at the goal. Kinematic model only.
* ``flyable``: forward flight only. The references follow the descent
  direction of Phi (sgn(p_i) fixed to -1) and u is clamped to the agent's
  speed envelope [min_speed, max_speed] (a negative raw u becomes the minimum
  speed). Rate and angle limits are applied by the flight model's envelope
  clipping; capture at the goal by :mod:`atm_dnf.run.capture`.

Neighbour radius. With a sensing radius d_s and the product form, a neighbour
farther than d_s contributes b_ij = 1 exactly (log G_i gains 0, its gradient
is 0), so it cannot change the command: the planner asks for the tracks within
``d_s`` plus ``NEIGHBOUR_MARGIN`` (the displaced positions of the d/dt phi_nh
difference move by at most 1e-6 workspace radii each). The relations form
lets a saturated neighbour (b_ij = 1) still enter the relations of the m
nearest, so it asks for every track.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from atm_dnf.planners.dnf import kernels
from atm_dnf.planners.dnf.control import ControlGains
from atm_dnf.planners.dnf.potential import PotentialParams
from atm_dnf.planners.observation import Observation, PlanOutput
from atm_dnf.scenario.model import PlannerParams, Scenario

NEIGHBOUR_MARGIN = 1e-4
"""[workspace radii] added to the sensing radius when listing neighbours (100 x the
largest relative displacement of the d/dt phi_nh difference)."""


def kernel_parameters(
    potential: PotentialParams,
    gains: ControlGains,
    world_radius_m: float,
    speed_policy: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``fp`` (float64) and ``ip`` (int64) parameter arrays of the kernels."""
    for name, value, allowed in (
        ("collision_form", potential.collision_form, ("product", "relations")),
        ("f_form", potential.f_form, ("cubic", "quintic")),
        ("workspace_form", potential.workspace_form, ("paper", "smooth")),
        ("speed_policy", speed_policy, ("paper", "flyable")),
    ):
        if value not in allowed:
            raise ValueError(f"unknown {name} {value!r}")
    fp = np.zeros(kernels.N_FLOAT_PARAMS)
    fp[kernels.F_K] = potential.k
    fp[kernels.F_EPS_NH] = potential.eps_nh
    fp[kernels.F_X] = potential.X
    fp[kernels.F_Y] = potential.Y
    fp[kernels.F_LAMBDA] = potential.relation_lambda
    fp[kernels.F_H] = potential.relation_h
    fp[kernels.F_SENSING] = -1.0 if potential.sensing_radius is None else potential.sensing_radius
    fp[kernels.F_K_U] = gains.k_u
    fp[kernels.F_K_Z] = gains.k_z
    fp[kernels.F_K_PHI1], fp[kernels.F_K_PHI2], fp[kernels.F_K_PHI3] = gains.k_phi
    fp[kernels.F_EPS] = gains.eps
    fp[kernels.F_U_BOUND] = gains.u_bound
    fp[kernels.F_SCALE] = 1.0 / world_radius_m
    fp[kernels.F_RADIUS] = world_radius_m
    fp[kernels.F_LOG_X] = np.log(potential.X)
    ip = np.zeros(kernels.N_INT_PARAMS, dtype=np.int64)
    ip[kernels.I_RELATIONS] = potential.collision_form == "relations"
    ip[kernels.I_QUINTIC] = potential.f_form == "quintic"
    ip[kernels.I_SMOOTH_WORKSPACE] = potential.workspace_form == "smooth"
    ip[kernels.I_MAX_RELATION_NEIGHBOURS] = potential.max_relation_neighbours
    ip[kernels.I_FORWARD_ONLY] = speed_policy == "flyable"
    ip[kernels.I_HAS_BOUNDS] = speed_policy == "flyable"
    relations = potential.collision_form == "relations"
    masks, levels, offsets = kernels.relation_tables(
        potential.max_relation_neighbours if relations else 0
    )
    return fp, np.concatenate([ip, offsets, masks, levels])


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
    speed_policy: str
    _fp: np.ndarray = field(init=False, repr=False, compare=False)
    _ip: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        fp, ip = kernel_parameters(
            self.potential, self.gains, self.world_radius_m, self.speed_policy
        )
        object.__setattr__(self, "_fp", fp)
        object.__setattr__(self, "_ip", ip)

    @staticmethod
    def from_params(params: PlannerParams, world_radius_m: float, speed_policy: str) -> DNFPlanner:
        """Build from the scenario's ``[planner]`` table."""
        return DNFPlanner(
            PotentialParams.from_planner_params(params, world_radius_m),
            ControlGains.from_planner_params(params),
            world_radius_m,
            speed_policy,
        )

    @staticmethod
    def from_scenario(scenario: Scenario) -> DNFPlanner:
        """Build from a scenario."""
        return DNFPlanner.from_params(
            scenario.planner, scenario.world.radius_m, scenario.simulation.speed_policy
        )

    @property
    def neighbour_radius_m(self) -> float | None:
        """Range [m] beyond which a track cannot change a command (module docstring)."""
        sensing = self.potential.sensing_radius
        if sensing is None or self.potential.collision_form != "product":
            return None
        return (sensing + NEIGHBOUR_MARGIN) * self.world_radius_m

    def diagnostics(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the kernel: u [m/s] (M,), omega [rad/s] (M, 3), diagnostics (D, M).

        The rows of the diagnostics are the ``D_*`` constants of
        :mod:`atm_dnf.planners.dnf.kernels`.
        """
        m = obs.position_m.shape[0]
        u = np.empty(m)
        omega = np.empty((m, 3))
        diag = np.empty((kernels.N_DIAGNOSTICS, m))
        kernels.plan_kernel(
            obs.position_m,
            obs.radius_m,
            obs.orientation_rad,
            obs.goal_m,
            obs.goal_attitude_rad,
            obs.nbr_indptr,
            obs.nbr_position_m,
            obs.nbr_radius_m,
            obs.nbr_velocity_mps,
            obs.min_speed_mps,
            obs.max_speed_mps,
            self._fp,
            self._ip,
            u,
            omega,
            diag,
        )
        return u, omega, diag

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands of every agent in ``obs`` (agent i from its row and list only).

        Returns
        -------
        PlanOutput
            ``u_mps`` (M,) [m/s], ``omega_radps`` (M, 3) [rad/s], Phi_i,
            V_i, the guard flags, and the feed-forward part of omega: (0, d/dt
            phi_hat_2, d/dt phi_hat_3) (the bank law (3b) has none).
        """
        u, omega, diag = self.diagnostics(obs)
        feedforward = np.zeros(omega.shape)
        feedforward[:, 1] = diag[kernels.D_RATE_EL]
        feedforward[:, 2] = diag[kernels.D_RATE_AZ]
        return PlanOutput(
            u_mps=u,
            omega_radps=omega,
            phi=diag[kernels.D_PHI],
            lyapunov_terms=diag[kernels.D_V],
            guard_active=diag[kernels.D_GUARD] != 0.0,
            omega_feedforward_radps=feedforward,
        )
