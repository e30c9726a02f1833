"""What one aircraft knows when it plans: the Observation.

An :class:`Observation` holds a batch of M agents (the leading axis); for each,
its own state, its own goal, and its K received neighbour tracks. There is no
field through which another agent's goal or true state could reach a
planner: decentralisation is built into the type. Planners are vectorised
over the agent axis but never reduce across it, so planning a batch equals
planning each agent alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from atm_dnf.state import BoolArray, Envelope, FleetState, FloatArray
from atm_dnf.surveillance.tracks import TrackTable


@dataclass(frozen=True)
class Observation:
    """Inputs of M independent planners.

    Attributes
    ----------
    position_m : ndarray, shape (M, 3)
        Own position, NED [m].
    orientation_rad : ndarray, shape (M, 3)
        Own (bank, elevation, azimuth) [rad].
    speed_mps : ndarray, shape (M,)
        Own speed [m/s].
    radius_m : ndarray, shape (M,)
        Own protected radius [m].
    goal_m : ndarray, shape (M, 3)
        Own goal position, NED [m].
    goal_attitude_rad : ndarray, shape (M, 2)
        Own goal (elevation, azimuth) [rad].
    nbr_position_m : ndarray, shape (M, K, 3)
        Received neighbour positions [m].
    nbr_orientation_rad : ndarray, shape (M, K, 3)
        Received neighbour (bank, elevation, azimuth) of the velocity [rad].
    nbr_speed_mps : ndarray, shape (M, K)
        Received neighbour speeds [m/s].
    nbr_radius_m : ndarray, shape (M, K)
        Neighbour protected radii [m].
    nbr_valid : ndarray of bool, shape (M, K)
        Which neighbour slots hold a usable track.
    min_speed_mps, max_speed_mps : ndarray, shape (M,)
        Own speed envelope [m/s] for the ``flyable`` policy (NaN when the
        agent has no aircraft profile).
    """

    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: FloatArray
    radius_m: FloatArray
    goal_m: FloatArray
    goal_attitude_rad: FloatArray
    nbr_position_m: FloatArray
    nbr_orientation_rad: FloatArray
    nbr_speed_mps: FloatArray
    nbr_radius_m: FloatArray
    nbr_valid: BoolArray
    min_speed_mps: FloatArray
    max_speed_mps: FloatArray

    @property
    def n_agents(self) -> int:
        """Batch size M."""
        return int(self.position_m.shape[0])

    def select(self, index: int | slice | np.ndarray) -> Observation:
        """Sub-batch along the agent axis (keeps the axis for a single int)."""
        if isinstance(index, int | np.integer):
            index = slice(int(index), int(index) + 1)
        return Observation(
            self.position_m[index],
            self.orientation_rad[index],
            self.speed_mps[index],
            self.radius_m[index],
            self.goal_m[index],
            self.goal_attitude_rad[index],
            self.nbr_position_m[index],
            self.nbr_orientation_rad[index],
            self.nbr_speed_mps[index],
            self.nbr_radius_m[index],
            self.nbr_valid[index],
            self.min_speed_mps[index],
            self.max_speed_mps[index],
        )


def build_observations(
    own: FleetState,
    radius_m: FloatArray,
    goal_m: FloatArray,
    goal_attitude_rad: FloatArray,
    tracks: TrackTable,
    envelope: Envelope | None = None,
) -> Observation:
    """Assemble one Observation per aircraft from its own data and its track row.

    Agent i's neighbour slots are all j != i in increasing index order (K = N - 1),
    followed by the G track columns of unregistered transmitters if the table has
    them (MAVLink surveillance with ghost intruders: K = N - 1 + G).
    Only ``own`` row i, goal row i and track row i enter observation i.

    Parameters
    ----------
    own : FleetState
        Own states (each agent knows its own state), N aircraft.
    radius_m : ndarray, shape (N,)
        Own protected radii [m].
    goal_m : ndarray, shape (N, 3)
        Goals [m].
    goal_attitude_rad : ndarray, shape (N, 2)
        Goal (elevation, azimuth) [rad].
    tracks : TrackTable
        N x N received tracks.
    envelope : Envelope or None
        Own flight envelopes (``flyable`` policy).
    """
    n = own.n_agents
    others = neighbour_index(n)  # (N, N-1)
    if tracks.n_tracks > n:  # MAVLink: slots of unregistered transmitters follow the fleet
        extra = np.broadcast_to(np.arange(n, tracks.n_tracks), (n, tracks.n_tracks - n))
        others = np.concatenate([others, extra], axis=1)
    rows = np.arange(n)[:, None]
    return Observation(
        position_m=own.position_m,
        orientation_rad=own.orientation_rad,
        speed_mps=own.speed_mps,
        radius_m=np.asarray(radius_m, dtype=float),
        goal_m=np.asarray(goal_m, dtype=float),
        goal_attitude_rad=np.asarray(goal_attitude_rad, dtype=float),
        nbr_position_m=tracks.position_m[rows, others],
        nbr_orientation_rad=tracks.orientation_rad[rows, others],
        nbr_speed_mps=tracks.speed_mps[rows, others],
        nbr_radius_m=tracks.radius_m[rows, others],
        nbr_valid=tracks.valid[rows, others] & own.active[:, None],
        min_speed_mps=np.full(n, np.nan) if envelope is None else envelope.min_speed_mps,
        max_speed_mps=np.full(n, np.nan) if envelope is None else envelope.max_speed_mps,
    )


def neighbour_index(n_agents: int) -> np.ndarray:
    """Indices j != i for every i, shape (N, N - 1), increasing along each row."""
    idx = np.broadcast_to(np.arange(n_agents), (n_agents, n_agents))
    mask = ~np.eye(n_agents, dtype=bool)
    return idx[mask].reshape(n_agents, n_agents - 1)


@dataclass(frozen=True)
class PlanOutput:
    """Commands and diagnostics of M planners.

    Attributes
    ----------
    u_mps : ndarray, shape (M,)
        Forward speed command [m/s].
    omega_radps : ndarray, shape (M, 3)
        (bank, elevation, azimuth) rate commands [rad/s].
    phi : ndarray, shape (M,)
        Potential Phi_i at the observation (NaN for planners without one).
    lyapunov_terms : ndarray, shape (M,)
        Agent i's term V_i of eq. (6) (NaN for planners without one).
    guard_active : ndarray of bool, shape (M,)
        Whether the speed bound (guard for P_i -> 0) clipped the command.
    """

    u_mps: FloatArray
    omega_radps: FloatArray
    phi: FloatArray
    lyapunov_terms: FloatArray
    guard_active: BoolArray


class Planner(Protocol):
    """Anything that turns observations into commands (DNF, baselines)."""

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands for each agent of ``obs``; row i depends on row i only."""
        ...
