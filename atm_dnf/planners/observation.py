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
    A loop that builds observations at every planner tick keeps an
    :class:`ObservationBuilder` instead (same arrays, less work per tick).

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
    builder = ObservationBuilder(radius_m, goal_m, goal_attitude_rad, envelope)
    return builder.from_tracks(own, tracks)


class ObservationBuilder:
    """Builds a fleet's Observations at every planner tick of a run.

    Holds what does not change from one planner tick to the next (own radii,
    goals and speed bounds as float arrays, the neighbour slots of each track
    table width), so that a tick costs one gather per neighbour field. The
    observations are those of :func:`build_observations`, array for array.

    Parameters
    ----------
    radius_m : ndarray, shape (N,)
        Own protected radii [m].
    goal_m : ndarray, shape (N, 3)
        Goals, NED [m].
    goal_attitude_rad : ndarray, shape (N, 2)
        Goal (elevation, azimuth) [rad].
    envelope : Envelope or None
        Own flight envelopes (``flyable`` policy); without one the speed
        bounds are NaN.
    """

    def __init__(
        self,
        radius_m: FloatArray,
        goal_m: FloatArray,
        goal_attitude_rad: FloatArray,
        envelope: Envelope | None = None,
    ) -> None:
        self.radius_m = np.asarray(radius_m, dtype=float)
        self.goal_m = np.asarray(goal_m, dtype=float)
        self.goal_attitude_rad = np.asarray(goal_attitude_rad, dtype=float)
        self.envelope = envelope
        self._slots: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def from_tracks(self, own: FleetState, tracks: TrackTable) -> Observation:
        """Observations of ``own``'s N aircraft from their rows of ``tracks``.

        Parameters
        ----------
        own : FleetState
            Own states, N aircraft.
        tracks : TrackTable
            Received tracks, shape (N, N + G).
        """
        n, m = own.n_agents, tracks.n_tracks
        _, flat = self._slot_index(n, m)
        rows = tracks.n_agents * m

        def gather(table: np.ndarray) -> np.ndarray:
            # row i, column others[i, k] of the (N, M, ...) table: one take on its rows
            return table.reshape(rows, *table.shape[2:]).take(flat, axis=0)

        return self._observation(
            own,
            nbr_position_m=gather(tracks.position_m),
            nbr_orientation_rad=gather(tracks.orientation_rad),
            nbr_speed_mps=gather(tracks.speed_mps),
            nbr_radius_m=gather(np.asarray(tracks.radius_m, dtype=float)),
            nbr_valid=gather(tracks.valid) & own.active[:, None],
        )

    def from_truth(self, own: FleetState, truth: FleetState, radius_m: FloatArray) -> Observation:
        """Observations with perfect tracks of ``truth`` (ideal surveillance).

        Equal, array for array, to ``from_tracks(own, TrackTable.from_truth(truth,
        radius_m))``, without building the (N, N) table: neighbour slot k of agent i
        is aircraft ``others[i, k]``, valid when both are active.

        Parameters
        ----------
        own : FleetState
            Own states, N aircraft.
        truth : FleetState
            True states the tracks copy, N aircraft.
        radius_m : ndarray, shape (N,)
            Protected radii of the tracked aircraft [m].
        """
        n = own.n_agents
        others, _ = self._slot_index(n, truth.n_agents)
        active = truth.active
        valid = active.take(others) & active[:n, None]
        if own.active is not active:  # else the receivers' own flags are already in
            valid &= own.active[:, None]
        return self._observation(
            own,
            nbr_position_m=truth.position_m.take(others, axis=0),
            nbr_orientation_rad=truth.orientation_rad.take(others, axis=0),
            nbr_speed_mps=truth.speed_mps.take(others),
            nbr_radius_m=np.asarray(radius_m, dtype=float).take(others),
            nbr_valid=valid,
        )

    def _observation(
        self,
        own: FleetState,
        nbr_position_m: FloatArray,
        nbr_orientation_rad: FloatArray,
        nbr_speed_mps: FloatArray,
        nbr_radius_m: FloatArray,
        nbr_valid: BoolArray,
    ) -> Observation:
        n = own.n_agents
        env = self.envelope
        return Observation(
            position_m=own.position_m,
            orientation_rad=own.orientation_rad,
            speed_mps=own.speed_mps,
            radius_m=self.radius_m,
            goal_m=self.goal_m,
            goal_attitude_rad=self.goal_attitude_rad,
            nbr_position_m=nbr_position_m,
            nbr_orientation_rad=nbr_orientation_rad,
            nbr_speed_mps=nbr_speed_mps,
            nbr_radius_m=nbr_radius_m,
            nbr_valid=nbr_valid,
            min_speed_mps=np.full(n, np.nan) if env is None else env.min_speed_mps,
            max_speed_mps=np.full(n, np.nan) if env is None else env.max_speed_mps,
        )

    def _slot_index(self, n_agents: int, n_tracks: int) -> tuple[np.ndarray, np.ndarray]:
        """Neighbour slots ``others`` (N, K) and their flat indices ``i * M + others``.

        Slots are every fleet column j != i, then the M - N columns of
        unregistered transmitters; computed once per table shape.
        """
        key = (n_agents, n_tracks)
        cached = self._slots.get(key)
        if cached is None:
            others = neighbour_index(n_agents)  # (N, N-1)
            if n_tracks > n_agents:  # MAVLink: slots of unregistered transmitters follow
                extra = np.broadcast_to(
                    np.arange(n_agents, n_tracks), (n_agents, n_tracks - n_agents)
                )
                others = np.concatenate([others, extra], axis=1)
            flat = np.arange(n_agents)[:, None] * n_tracks + others
            cached = (others, flat)
            self._slots[key] = cached
        return cached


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
