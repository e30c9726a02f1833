"""Tracks (what each aircraft knows of the others) and the Surveillance interface.

A :class:`Track` is what one receiver holds of one sender at one instant; a
:class:`TrackTable` holds every receiver's tracks of every sender: row ``i``
is everything agent ``i`` has received of every other agent ``j``, and the
planner sees nothing else of the others. Missing or stale tracks have
``valid[i, j] = False`` and behave as neighbours beyond the sensing radius,
so arrays keep fixed shapes. The diagonal is never valid.

:class:`Surveillance` is the interface the simulation loop and the run layer
use (and nothing else): ``reset``, ``update``, ``tracks`` during a run;
``statistics``, ``drain_events``, ``describe`` and ``tlog_bytes`` for the run
folder; ``close``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from atm_dnf.state import BoolArray, FleetState, FloatArray, check_shape, forward_unit_vector


@dataclass(frozen=True)
class Track:
    """What receiver ``i`` holds of sender ``j`` at one instant (one cell of a TrackTable).

    Attributes
    ----------
    position_m : ndarray, shape (3,)
        NED [m] (dead-reckoned if configured).
    orientation_rad : ndarray, shape (3,)
        (bank, elevation, azimuth) [rad]; elevation and azimuth are those of
        the sender's velocity.
    speed_mps : float
        Speed along that direction [m/s].
    radius_m : float
        Protected radius [m].
    age_s : float
        Age of the newest information [s] (``inf`` if nothing was received).
    valid : bool
        Whether the receiver may use it.
    """

    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: float
    radius_m: float
    age_s: float
    valid: bool


@dataclass(frozen=True)
class TrackTable:
    """What every receiver knows of every sender at one instant.

    Attributes
    ----------
    position_m : ndarray, shape (N, N, 3)
        ``[i, j]`` = position of j as known to i, NED [m]. MAVLink surveillance
        may append G columns (shape (N, N + G, ...) for every array) for
        transmitters outside the fleet; columns ``0..N-1`` are always the fleet.
    orientation_rad : ndarray, shape (N, N, 3)
        (bank, elevation, azimuth) of j as known to i [rad]. Elevation and
        azimuth are those of j's velocity vector, so that
        ``speed * J(elevation, azimuth)`` is j's velocity.
    speed_mps : ndarray, shape (N, N)
        Speed of j along that direction [m/s].
    radius_m : ndarray, shape (N, N)
        Protected radius of j [m] (public registry data, like the aircraft type).
    age_s : ndarray, shape (N, N)
        Age of the newest information on j at i [s].
    valid : ndarray of bool, shape (N, N)
        Whether i has a usable track of j.
    velocity_mps : ndarray, shape (N, N, 3), or None
        ``speed * J(elevation, azimuth)`` of every track [m/s], if its maker
        has it at hand (MAVLink surveillance computes it once per stored
        report); None: :meth:`track_velocity_mps` computes it.
    """

    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: FloatArray
    radius_m: FloatArray
    age_s: FloatArray
    valid: BoolArray
    velocity_mps: FloatArray | None = None

    def __post_init__(self) -> None:
        n = self.valid.shape[0]
        # Columns beyond N (MAVLink surveillance only) are unregistered transmitters.
        m = self.valid.shape[1] if self.valid.ndim == 2 and self.valid.shape[1] > n else n
        check_shape("position_m", self.position_m, (n, m, 3))
        check_shape("orientation_rad", self.orientation_rad, (n, m, 3))
        check_shape("speed_mps", self.speed_mps, (n, m))
        check_shape("radius_m", self.radius_m, (n, m))
        check_shape("age_s", self.age_s, (n, m))
        check_shape("valid", self.valid, (n, m))
        if self.velocity_mps is not None:
            check_shape("velocity_mps", self.velocity_mps, (n, m, 3))

    @property
    def n_agents(self) -> int:
        """Number of aircraft N."""
        return int(self.valid.shape[0])

    @property
    def n_tracks(self) -> int:
        """Number of track columns: N, plus the slots for unregistered transmitters
        (e.g. a ghost intruder) that MAVLink surveillance may add after them."""
        return int(self.valid.shape[1])

    def track_velocity_mps(self) -> FloatArray:
        """Velocity of every track, ``speed * J(elevation, azimuth)``, shape (N, N + G, 3)
        [m/s] NED (``velocity_mps`` if given; the same values element by element)."""
        if self.velocity_mps is not None:
            return self.velocity_mps
        o = self.orientation_rad
        return self.speed_mps[..., None] * forward_unit_vector(o[..., 1], o[..., 2])

    def track(self, receiver: int, sender: int) -> Track:
        """The :class:`Track` of column ``sender`` at row ``receiver``."""
        i, j = receiver, sender
        return Track(
            self.position_m[i, j].copy(),
            self.orientation_rad[i, j].copy(),
            float(self.speed_mps[i, j]),
            float(self.radius_m[i, j]),
            float(self.age_s[i, j]),
            bool(self.valid[i, j]),
        )

    @staticmethod
    def from_truth(truth: FleetState, radius_m: FloatArray) -> TrackTable:
        """Perfect, zero-age tracks of every active aircraft (``ideal`` surveillance).

        Parameters
        ----------
        truth : FleetState
            True state, N aircraft.
        radius_m : ndarray, shape (N,)
            Protected radii [m].
        """
        n = truth.n_agents
        valid = np.broadcast_to(truth.active[None, :] & truth.active[:, None], (n, n)).copy()
        np.fill_diagonal(valid, False)
        return TrackTable(
            position_m=np.broadcast_to(truth.position_m[None, :, :], (n, n, 3)).copy(),
            orientation_rad=np.broadcast_to(truth.orientation_rad[None, :, :], (n, n, 3)).copy(),
            speed_mps=np.broadcast_to(truth.speed_mps[None, :], (n, n)).copy(),
            radius_m=np.broadcast_to(np.asarray(radius_m, dtype=float)[None, :], (n, n)).copy(),
            age_s=np.zeros((n, n)),
            valid=valid,
        )


@dataclass(frozen=True)
class TruthTracks:
    """Perfect tracks, given as the truth they copy (ideal surveillance).

    Stands for ``TrackTable.from_truth(truth, radius_m)`` without building the
    (N, N) table: a caller that needs only each agent's neighbour slots can
    gather them from ``truth`` directly
    (:meth:`atm_dnf.planners.observation.ObservationBuilder.from_truth`).

    Attributes
    ----------
    truth : FleetState
        True state of the N aircraft.
    radius_m : ndarray, shape (N,)
        Protected radii [m].
    """

    truth: FleetState
    radius_m: FloatArray

    def table(self) -> TrackTable:
        """The track table these tracks stand for, shape (N, N)."""
        return TrackTable.from_truth(self.truth, self.radius_m)


@dataclass
class LinkStatistics:
    """Message counts of one receiving aircraft (MAVLink surveillance).

    All counts are of packets addressed to / received by this aircraft,
    except ``sent`` (broadcasts by this aircraft).
    """

    sent: int = 0
    delivered: int = 0
    dropped: int = 0
    rejected: int = 0
    track_age_sum_s: float = 0.0
    track_age_samples: int = 0

    @property
    def mean_track_age_s(self) -> float:
        """Mean age of valid tracks at the planner ticks [s] (NaN if none)."""
        if self.track_age_samples == 0:
            return float("nan")
        return self.track_age_sum_s / self.track_age_samples


@dataclass(frozen=True)
class SurveillanceEvent:
    """Something a study should know about (a rejected forgery, a lost link...)."""

    t_s: float
    agent: int
    kind: str
    detail: str


class Surveillance(ABC):
    """Carries the true state of every aircraft to every other aircraft.

    The simulation calls :meth:`update` on every physics tick with the truth
    (the implementation decides when a broadcast is due) and
    :meth:`tracks` on every planner tick.
    """

    @abstractmethod
    def reset(self, truth: FleetState, t_s: float) -> None:
        """Start a run with the fleet at ``truth`` at time ``t_s`` [s]."""

    @abstractmethod
    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        """Observe the truth at physics tick ``tick`` (time ``t_s`` [s])."""

    @abstractmethod
    def tracks(self, t_s: float) -> TrackTable:
        """The track table at time ``t_s`` [s] (dead-reckoned if configured)."""

    def truth_tracks(self, t_s: float) -> TruthTracks | None:
        """The tracks at ``t_s`` [s] as the truth they copy, if they are perfect.

        A caller may use the result instead of :meth:`tracks` (same tracks,
        without the (N, N) table). The default, for every surveillance whose
        tracks are not a plain copy of the truth, or whose :meth:`tracks` has
        side effects (statistics, events), is None: call :meth:`tracks`.
        """
        return None

    def statistics(self) -> list[LinkStatistics]:
        """Per-aircraft message statistics; empty for ``ideal``."""
        return []

    def drain_events(self) -> list[SurveillanceEvent]:
        """Events since the last call (and forget them)."""
        return []

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """Settings and totals for the run manifest (JSON-ready; ``"kind"`` first)."""

    def tlog_bytes(self) -> bytes:
        """Every MAVLink packet transmitted so far, in ``.tlog`` format
        (``traffic.tlog``); empty for surveillance that transmits nothing."""
        return b""

    def close(self) -> None:
        """Release sockets and files; the default does nothing."""


@dataclass
class IdealSurveillance(Surveillance):
    """Tracks equal the truth at every planner tick: no quantisation, no delay.

    Parameters
    ----------
    radius_m : ndarray, shape (N,)
        Protected radii of the aircraft [m].
    """

    radius_m: FloatArray
    _truth: FleetState | None = field(default=None, init=False, repr=False)

    def reset(self, truth: FleetState, t_s: float) -> None:
        self._truth = truth

    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        self._truth = truth

    def tracks(self, t_s: float) -> TrackTable:
        if self._truth is None:
            raise RuntimeError("IdealSurveillance.reset() must be called first")
        return TrackTable.from_truth(self._truth, self.radius_m)

    def truth_tracks(self, t_s: float) -> TruthTracks | None:
        """The truth of the last update with the radii (None if a subclass
        replaces :meth:`tracks`, whose table may then differ from the truth)."""
        if type(self).tracks is not IdealSurveillance.tracks:
            return None
        if self._truth is None:
            raise RuntimeError("IdealSurveillance.reset() must be called first")
        return TruthTracks(self._truth, self.radius_m)

    def describe(self) -> dict[str, Any]:
        """Settings for the run manifest."""
        return {"kind": "ideal"}
