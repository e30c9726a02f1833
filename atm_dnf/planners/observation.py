"""What one aircraft knows when it plans: the Observation.

An :class:`Observation` holds a batch of M agents (the leading axis); for each,
its own state, its own goal, and the list of neighbour tracks it received. There
is no field through which another agent's goal or true state could reach a
planner: decentralisation is built into the type. Planners never reduce across
agents, so planning a batch equals planning each agent alone.

Neighbour lists are CSR-style (compressed sparse rows): agent i's neighbours
are the entries ``nbr_indptr[i]:nbr_indptr[i + 1]`` of the per-entry arrays,
in increasing track column. Only usable tracks are listed (there are no
invalid slots); with a neighbour radius, only tracks within it of the agent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from atm_dnf.planners.truth_kernel import gather_truth_tracks
from atm_dnf.state import BoolArray, Envelope, FleetState, FloatArray
from atm_dnf.surveillance.tracks import TrackTable

IntArray = np.ndarray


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
    nbr_indptr : ndarray of int64, shape (M + 1,)
        Agent i's neighbours are entries ``nbr_indptr[i]:nbr_indptr[i + 1]``.
    nbr_track : ndarray of int64, shape (E,)
        Track column of each entry (the sender's fleet index, or N + g for
        the g-th unregistered transmitter of MAVLink surveillance).
    nbr_position_m : ndarray, shape (E, 3)
        Received neighbour positions [m].
    nbr_velocity_mps : ndarray, shape (E, 3)
        Received neighbour velocities, NED [m/s] (speed times J(elevation,
        azimuth) of the track).
    nbr_radius_m : ndarray, shape (E,)
        Neighbour protected radii [m].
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
    nbr_indptr: IntArray
    nbr_track: IntArray
    nbr_position_m: FloatArray
    nbr_velocity_mps: FloatArray
    nbr_radius_m: FloatArray
    min_speed_mps: FloatArray
    max_speed_mps: FloatArray

    @property
    def n_agents(self) -> int:
        """Batch size M."""
        return int(self.position_m.shape[0])

    @property
    def n_entries(self) -> int:
        """Total number of neighbour entries E."""
        return int(self.nbr_track.shape[0])

    def entry_agent(self) -> IntArray:
        """The agent each entry belongs to, shape (E,) (increasing)."""
        return np.repeat(np.arange(self.n_agents), np.diff(self.nbr_indptr))

    def select(self, index: int | slice | np.ndarray) -> Observation:
        """Sub-batch along the agent axis (keeps the axis for a single int)."""
        if isinstance(index, int | np.integer):
            index = slice(int(index), int(index) + 1)
        agents = np.arange(self.n_agents)[index]
        starts, stops = self.nbr_indptr[agents], self.nbr_indptr[agents + 1]
        counts = stops - starts
        indptr = np.zeros(agents.size + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        entries = np.repeat(starts - indptr[:-1], counts) + np.arange(indptr[-1])
        return Observation(
            self.position_m[agents],
            self.orientation_rad[agents],
            self.speed_mps[agents],
            self.radius_m[agents],
            self.goal_m[agents],
            self.goal_attitude_rad[agents],
            indptr,
            self.nbr_track[entries],
            self.nbr_position_m[entries],
            self.nbr_velocity_mps[entries],
            self.nbr_radius_m[entries],
            self.min_speed_mps[agents],
            self.max_speed_mps[agents],
        )


def build_observations(
    own: FleetState,
    radius_m: FloatArray,
    goal_m: FloatArray,
    goal_attitude_rad: FloatArray,
    tracks: TrackTable,
    envelope: Envelope | None = None,
    neighbour_radius_m: float | None = None,
) -> Observation:
    """Assemble one Observation per aircraft from its own data and its track row.

    Agent i's neighbours are its valid track columns j != i in increasing
    order, the N fleet columns then the G columns of unregistered transmitters
    if the table has them (MAVLink surveillance with ghost intruders); with
    ``neighbour_radius_m``, only those whose received position lies within it
    of agent i's own position. Only ``own`` row i, goal row i and track row i
    enter observation i. A loop that builds observations at every planner tick
    keeps an :class:`ObservationBuilder` instead.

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
        N x (N + G) received tracks.
    envelope : Envelope or None
        Own flight envelopes (``flyable`` policy).
    neighbour_radius_m : float or None
        Range beyond which a track cannot affect the planner [m]; None: all.
    """
    builder = ObservationBuilder(radius_m, goal_m, goal_attitude_rad, envelope, neighbour_radius_m)
    return builder.from_tracks(own, tracks)


class ObservationBuilder:
    """Builds a fleet's Observations at every planner tick of a run.

    Holds what does not change from one planner tick to the next (own radii,
    goals and speed bounds as float arrays, the neighbour radius).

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
    neighbour_radius_m : float or None
        Tracks farther than this from the agent are not listed [m] (the
        planner's ``neighbour_radius_m``); None lists every usable track.
    """

    def __init__(
        self,
        radius_m: FloatArray,
        goal_m: FloatArray,
        goal_attitude_rad: FloatArray,
        envelope: Envelope | None = None,
        neighbour_radius_m: float | None = None,
    ) -> None:
        self.radius_m = np.ascontiguousarray(radius_m, dtype=float)
        self.goal_m = np.ascontiguousarray(goal_m, dtype=float)
        self.goal_attitude_rad = np.ascontiguousarray(goal_attitude_rad, dtype=float)
        n = self.radius_m.shape[0]
        self.min_speed_mps = np.full(n, np.nan) if envelope is None else envelope.min_speed_mps
        self.max_speed_mps = np.full(n, np.nan) if envelope is None else envelope.max_speed_mps
        self.neighbour_radius_m = neighbour_radius_m
        self._all_pairs_key: tuple[bytes, bytes] | None = None  # masks of the cached pairs
        self._all_pairs_cache: tuple[IntArray, IntArray] = (np.zeros(1, np.int64),) * 2
        self._listed_key: tuple[bytes, tuple[int, ...], bytes] | None = None  # from_tracks' masks
        self._listed_cache: tuple[IntArray, IntArray, IntArray] = (np.zeros(1, np.int64),) * 3

    def from_tracks(self, own: FleetState, tracks: TrackTable) -> Observation:
        """Observations of ``own``'s N aircraft from their rows of ``tracks``.

        Parameters
        ----------
        own : FleetState
            Own states, N aircraft.
        tracks : TrackTable
            Received tracks, shape (N, N + G).
        """
        if self.neighbour_radius_m is None:
            # The listed tracks depend on the two masks only: kept until one changes.
            key = (tracks.valid.tobytes(), tracks.valid.shape, own.active.tobytes())
            if key != self._listed_key:
                self._listed_cache = self._listed(own, tracks)
                self._listed_key = key
            indptr, cols, cell = self._listed_cache
        else:
            indptr, cols, cell = self._listed(own, tracks)
        return self._observation(
            own,
            indptr,
            cols,
            tracks.position_m.reshape(-1, 3).take(cell, axis=0),
            tracks.track_velocity_mps().reshape(-1, 3).take(cell, axis=0),
            np.asarray(tracks.radius_m, dtype=float).reshape(-1).take(cell),
        )

    def _listed(self, own: FleetState, tracks: TrackTable) -> tuple[IntArray, IntArray, IntArray]:
        """(indptr, track column, flat table index) of the listed tracks, row-major."""
        n = own.n_agents
        listed = tracks.valid & own.active[:, None]
        listed[np.arange(n), np.arange(n)] = False  # never one's own track
        if self.neighbour_radius_m is not None:
            gap = tracks.position_m - own.position_m[:, None, :]
            listed &= np.einsum("ijc,ijc->ij", gap, gap) <= self.neighbour_radius_m**2
        rows, cols = np.nonzero(listed)  # row-major: by agent, then by column
        cell = rows * listed.shape[1] + cols  # flat (row, column) index: one take per array
        return _indptr(rows, n), cols.astype(np.int64), cell

    def from_truth(self, own: FleetState, truth: FleetState, radius_m: FloatArray) -> Observation:
        """Observations with perfect tracks of ``truth`` (ideal surveillance).

        Equal, array for array, to ``from_tracks(own, TrackTable.from_truth(truth,
        radius_m))``, without building the (N, N) table: agent i lists every
        active aircraft j != i (within the neighbour radius, found with a k-d
        tree) when i itself is active in both ``own`` and ``truth``. Velocities
        are computed once per aircraft.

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
        receiving = own.active & truth.active[:n]
        if self.neighbour_radius_m is None:
            # Every pair: it depends on the two masks only, so it is kept until one changes.
            key = (receiving.tobytes(), truth.active.tobytes())
            if key != self._all_pairs_key:
                rows, cols = _all_pairs(np.flatnonzero(receiving), np.flatnonzero(truth.active), n)
                self._all_pairs_cache = (_indptr(rows, n), cols)
                self._all_pairs_key = key
            indptr, cols = self._all_pairs_cache
        else:
            rows, cols = _pairs_within(
                own.position_m,
                receiving,
                truth.position_m,
                np.flatnonzero(truth.active),
                self.neighbour_radius_m,
            )
            indptr = _indptr(rows, n)
        # velocities once per aircraft, then the listed entries: one compiled call
        position, velocity, radius = gather_truth_tracks(
            cols,
            truth.position_m,
            truth.speed_mps,
            truth.orientation_rad,
            np.asarray(radius_m, dtype=float),
        )
        return self._observation(own, indptr, cols, position, velocity, radius)

    def _observation(
        self,
        own: FleetState,
        indptr: IntArray,
        track: IntArray,
        nbr_position_m: FloatArray,
        nbr_velocity_mps: FloatArray,
        nbr_radius_m: FloatArray,
    ) -> Observation:
        return Observation(
            position_m=own.position_m,
            orientation_rad=own.orientation_rad,
            speed_mps=own.speed_mps,
            radius_m=self.radius_m,
            goal_m=self.goal_m,
            goal_attitude_rad=self.goal_attitude_rad,
            nbr_indptr=indptr,
            nbr_track=track,
            nbr_position_m=nbr_position_m,
            nbr_velocity_mps=nbr_velocity_mps,
            nbr_radius_m=nbr_radius_m,
            min_speed_mps=self.min_speed_mps,
            max_speed_mps=self.max_speed_mps,
        )


def _indptr(rows: IntArray, n_agents: int) -> IntArray:
    """CSR row pointer of the sorted row index of every entry, shape (N + 1,)."""
    indptr = np.zeros(n_agents + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_agents), out=indptr[1:])
    return indptr


def _all_pairs(receivers: IntArray, senders: IntArray, n_agents: int) -> tuple[IntArray, IntArray]:
    """Every (receiver, sender) pair with receiver != sender, sorted by receiver then sender."""
    rows = np.repeat(receivers, senders.size)
    cols = np.tile(senders, receivers.size)
    keep = rows != cols
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


def _pairs_within(
    own_position_m: FloatArray,
    receiving: BoolArray,
    sender_position_m: FloatArray,
    senders: IntArray,
    radius_m: float,
) -> tuple[IntArray, IntArray]:
    """(receiver, sender) pairs at most ``radius_m`` apart, receiver != sender, sorted.

    Parameters
    ----------
    own_position_m : ndarray, shape (N, 3)
        Receivers' own positions [m].
    receiving : ndarray of bool, shape (N,)
        Which receivers plan.
    sender_position_m : ndarray, shape (S_all, 3)
        Senders' positions [m].
    senders : ndarray of int, shape (S,)
        Which senders are listed (their rows of ``sender_position_m``).
    radius_m : float
    """
    receivers = np.flatnonzero(receiving)
    if receivers.size == 0 or senders.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    n_all = max(own_position_m.shape[0], sender_position_m.shape[0])
    if own_position_m is sender_position_m:  # one k-d tree: every pair found once
        pairs = cKDTree(sender_position_m[senders]).query_pairs(radius_m, output_type="ndarray")
        a, b = senders[pairs[:, 0]], senders[pairs[:, 1]]
        rows, cols = np.concatenate([a, b]), np.concatenate([b, a])
        keep = receiving[rows]
    else:
        tree_r = cKDTree(own_position_m[receivers])
        tree_s = cKDTree(sender_position_m[senders])
        found = tree_r.sparse_distance_matrix(tree_s, radius_m, output_type="ndarray")
        rows, cols = receivers[found["i"]], senders[found["j"]]
        keep = rows != cols
    key = rows[keep].astype(np.int64) * n_all + cols[keep]
    key.sort()  # by receiver, then by sender
    return key // n_all, key % n_all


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
    omega_feedforward_radps : ndarray, shape (M, 3), or None
        The feed-forward part of ``omega_radps`` (the DNF's d/dt phi_hat of (3b), (3c));
        the rest is feedback. None: no feed-forward part (the baselines), i.e. zero.
    """

    u_mps: FloatArray
    omega_radps: FloatArray
    phi: FloatArray
    lyapunov_terms: FloatArray
    guard_active: BoolArray
    omega_feedforward_radps: FloatArray | None = None


class Planner(Protocol):
    """Anything that turns observations into commands (DNF, baselines).

    ``neighbour_radius_m`` is the range [m] beyond which a track cannot change
    the planner's commands (None: any track can); the simulation lists only
    the tracks within it.
    """

    @property
    def neighbour_radius_m(self) -> float | None:
        """Range [m] beyond which tracks do not matter, or None."""
        ...

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands for each agent of ``obs``; agent i's depend on its own row and list only."""
        ...
