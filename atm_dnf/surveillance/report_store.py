"""What each receiver has decoded so far, and the track rows built from it.

Where it sits: a :class:`ReportStore` holds, for R receivers and S sender
slots, the newest decoded position report and attitude report; it is the only
state the planner's tracks come from. :class:`MavlinkSurveillance` keeps one
store with a row per aircraft; a single-aircraft process of the UDP transport
keeps a store with one row.

Slots ``0..N-1`` are the fleet (system id ``k + 1`` is slot ``k``); slots
``N..N+G-1`` are taken, per receiver and first come first served, by
transmitters that are not in the fleet (unregistered traffic such as a ghost
intruder), which get the largest protected radius of the fleet.

Building a track (vectorised over receivers and slots):

* age = t - t_position (never negative; ``time_boot_ms`` has 1 ms resolution);
  valid iff a position report exists, age <= ``max_age_s`` and the slot is not
  the receiver's own;
* position = reported position (+ velocity * age if dead reckoning is on);
* direction and speed from the reported velocity v: elevation and azimuth of
  v and speed |v|; if the reported body attitude points against v (the paper's
  kinematic law may fly backwards) the speed is -|v| and the angles are those
  of -v, so that speed * J(elevation, azimuth) = v always; if v = 0 the angles
  are the attitude's. Bank is the attitude's roll (0 without attitude).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from atm_dnf.state import BoolArray, FloatArray
from atm_dnf.surveillance.codec import StateUpdate
from atm_dnf.surveillance.fields import icao_address
from atm_dnf.surveillance.fleet_broadcast import FleetBroadcast
from atm_dnf.surveillance.track_kernel import (
    derived_directions,
    derived_tracks,
    store_fleet_arrays,
)

# Rejection reasons decided by the store
OWN_ID = "own_system_id"
UNKNOWN_SENDER = "unknown_sender"
IDENTITY_MISMATCH = "identity_mismatch"

AGE_EPS_S = 1e-9  # [s] float slack in the age comparisons


class ReportStore:
    """Newest reports of S senders at R receivers.

    Parameters
    ----------
    fleet_system_ids : sequence of int, length N
        System id of every fleet aircraft (slot order).
    own_slots : sequence of int, length R
        Fleet slot of each receiver (never a valid track for it).
    n_foreign : int
        Number of slots for unregistered transmitters (G).
    """

    def __init__(
        self, fleet_system_ids: Sequence[int], own_slots: Sequence[int], n_foreign: int = 0
    ) -> None:
        self.fleet_system_ids = tuple(int(s) for s in fleet_system_ids)
        self.n_fleet = len(self.fleet_system_ids)
        self.n_foreign = int(n_foreign)
        self.own_slots = np.asarray(own_slots, dtype=np.int64)
        r, s = len(self.own_slots), self.n_fleet + self.n_foreign
        self.n_receivers, self.n_slots = r, s
        self._slot_of = {sid: k for k, sid in enumerate(self.fleet_system_ids)}
        self._icao = {sid: icao_address(sid) for sid in self.fleet_system_ids}
        # by system id 0..255: fleet slot (-1: not in the fleet) and registered ICAO address
        self._slot_table = np.full(256, -1, dtype=np.int64)
        self._icao_table = np.full(256, -1, dtype=np.int64)
        for sid, k in self._slot_of.items():
            self._slot_table[sid], self._icao_table[sid] = k, self._icao[sid]
        self.foreign_ids = np.zeros((r, self.n_foreign), dtype=np.int64)  # 0 = free slot
        self.has_position = np.zeros((r, s), dtype=bool)
        self.t_position_s = np.full((r, s), -np.inf)
        self.position_m = np.zeros((r, s, 3))
        self.velocity_mps = np.zeros((r, s, 3))
        self.has_attitude = np.zeros((r, s), dtype=bool)
        self.t_attitude_s = np.full((r, s), -np.inf)
        self.attitude_rad = np.zeros((r, s, 3))
        self._own = np.zeros((r, s), dtype=bool)
        self._own[np.arange(r), self.own_slots] = True
        self.version = 0  # bumped by every stored report (caches the derived angles)
        self._derived: tuple[int, FloatArray, FloatArray, FloatArray] | None = None
        self._usable_cache: tuple[int, BoolArray] | None = None

    def slot(self, receiver: int, system_id: int, *, allocate: bool = True) -> int | None:
        """Slot of ``system_id`` at ``receiver`` (allocating a foreign slot if free)."""
        k = self._slot_of.get(system_id)
        if k is not None:
            return k
        row = self.foreign_ids[receiver]
        hit = np.flatnonzero(row == system_id)
        if hit.size:
            return self.n_fleet + int(hit[0])
        if not allocate:
            return None
        free = np.flatnonzero(row == 0)
        if free.size == 0:
            return None
        row[free[0]] = system_id
        return self.n_fleet + int(free[0])

    def apply(self, receiver: int, update: StateUpdate) -> str | None:
        """Store ``update`` at ``receiver`` unless older than what is held.

        Returns
        -------
        str or None
            A rejection reason (own system id, unknown sender without a free
            slot, ICAO address not matching the system id), or None.
        """
        k = self._slot_of.get(update.system_id)
        if k is not None:
            if k == self.own_slots[receiver]:
                return OWN_ID
            if update.icao is not None and update.icao != self._icao[update.system_id]:
                return IDENTITY_MISMATCH
        else:
            k = self.slot(receiver, update.system_id)
            if k is None:
                return UNKNOWN_SENDER
        if update.position_m is not None and update.t_position_s is not None:
            if update.t_position_s >= self.t_position_s[receiver, k]:
                self.version += 1
                self.has_position[receiver, k] = True
                self.t_position_s[receiver, k] = update.t_position_s
                self.position_m[receiver, k] = update.position_m
                self.velocity_mps[receiver, k] = (
                    update.velocity_mps if update.velocity_mps is not None else 0.0
                )
        if update.attitude_rad is not None and update.t_attitude_s is not None:
            if update.t_attitude_s >= self.t_attitude_s[receiver, k]:
                self.version += 1
                self.has_attitude[receiver, k] = True
                self.t_attitude_s[receiver, k] = update.t_attitude_s
                self.attitude_rad[receiver, k] = update.attitude_rad
        return None

    def apply_fleet(self, receivers: np.ndarray, k: int, update: StateUpdate) -> None:
        """:meth:`apply` of one update from fleet slot ``k`` at many receivers at once.

        The caller has excluded receiver ``k`` itself and checked the identity.
        """
        r = np.asarray(receivers, dtype=np.int64)
        if update.position_m is not None and update.t_position_s is not None:
            rr = r[update.t_position_s >= self.t_position_s[r, k]]
            if rr.size:
                self.version += 1
                self.has_position[rr, k] = True
                self.t_position_s[rr, k] = update.t_position_s
                self.position_m[rr, k] = update.position_m
                self.velocity_mps[rr, k] = (
                    update.velocity_mps if update.velocity_mps is not None else 0.0
                )
        if update.attitude_rad is not None and update.t_attitude_s is not None:
            rr = r[update.t_attitude_s >= self.t_attitude_s[r, k]]
            if rr.size:
                self.version += 1
                self.has_attitude[rr, k] = True
                self.t_attitude_s[rr, k] = update.t_attitude_s
                self.attitude_rad[rr, k] = update.attitude_rad

    def apply_fleet_batch(self, entries: Sequence[tuple[np.ndarray, int, StateUpdate]]) -> None:
        """:meth:`apply_fleet` of many (receivers, slot, update) at once.

        Every (receiver, slot) pair must occur at most once in ``entries``
        (one broadcast instant: each sender once), so the order is irrelevant.
        """
        if not entries:
            return
        sizes = [len(rr) for rr, _, _ in entries]
        r = np.concatenate([rr for rr, _, _ in entries]).astype(np.int64)
        k = np.repeat(np.array([e[1] for e in entries], dtype=np.int64), sizes)
        ups = [e[2] for e in entries]
        nan3 = np.full(3, np.nan)
        has_p = np.repeat(
            [u.position_m is not None and u.t_position_s is not None for u in ups], sizes
        )
        t_p = np.repeat(
            [u.t_position_s if u.t_position_s is not None else -np.inf for u in ups], sizes
        )
        pos = np.repeat(
            [u.position_m if u.position_m is not None else nan3 for u in ups], sizes, axis=0
        )
        vel = np.repeat(
            [u.velocity_mps if u.velocity_mps is not None else np.zeros(3) for u in ups],
            sizes,
            axis=0,
        )
        has_a = np.repeat(
            [u.attitude_rad is not None and u.t_attitude_s is not None for u in ups], sizes
        )
        t_a = np.repeat(
            [u.t_attitude_s if u.t_attitude_s is not None else -np.inf for u in ups], sizes
        )
        att = np.repeat(
            [u.attitude_rad if u.attitude_rad is not None else nan3 for u in ups], sizes, axis=0
        )
        newer = has_p & (t_p >= self.t_position_s[r, k])
        if newer.any():
            self.version += 1
            rr, kk = r[newer], k[newer]
            self.has_position[rr, kk] = True
            self.t_position_s[rr, kk] = t_p[newer]
            self.position_m[rr, kk] = pos[newer]
            self.velocity_mps[rr, kk] = vel[newer]
        newer = has_a & (t_a >= self.t_attitude_s[r, k])
        if newer.any():
            self.version += 1
            rr, kk = r[newer], k[newer]
            self.has_attitude[rr, kk] = True
            self.t_attitude_s[rr, kk] = t_a[newer]
            self.attitude_rad[rr, kk] = att[newer]

    def apply_fleet_arrays(self, slots: np.ndarray, fleet: FleetBroadcast, to: BoolArray) -> None:
        """:meth:`apply_fleet_batch` of a decoded fleet broadcast, as arrays.

        Parameters
        ----------
        slots : ndarray of int, shape (M,)
            Fleet slot of each datagram's sender.
        fleet : FleetBroadcast
            What the M datagrams say.
        to : ndarray of bool, shape (M, R)
            ``[m, r]``: receiver r stores datagram m (never the sender itself;
            each (receiver, slot) at most once).
        """
        stored_position, stored_attitude = store_fleet_arrays(
            np.asarray(slots, dtype=np.int64),
            np.ascontiguousarray(to, dtype=bool),
            fleet.t_position_s,
            fleet.position_m,
            fleet.velocity_mps,
            fleet.t_attitude_s,
            fleet.attitude_rad,
            self.has_position,
            self.t_position_s,
            self.position_m,
            self.velocity_mps,
            self.has_attitude,
            self.t_attitude_s,
            self.attitude_rad,
        )
        self.version += int(stored_position) + int(stored_attitude)

    def fleet_slot(self, system_id: int) -> int | None:
        """Slot of a fleet system id (None if not in the fleet)."""
        return self._slot_of.get(system_id)

    def fleet_slots(self, system_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fleet_slot` and :meth:`expected_icao` of MAVLink system ids (0..255),
        shape (M,) each: -1 where the id is not in the fleet."""
        return self._slot_table[system_ids], self._icao_table[system_ids]

    def expected_icao(self, system_id: int) -> int:
        """Registered ICAO address of a fleet system id."""
        return self._icao[system_id]

    def build(
        self, t_s: float, *, dead_reckoning: bool, max_age_s: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
        """Track arrays at time ``t_s`` [s].

        Returns
        -------
        position_m : ndarray, shape (R, S, 3)
        orientation_rad : ndarray, shape (R, S, 3)
            (bank, elevation, azimuth); speed * J(elevation, azimuth) is the
            reported velocity.
        speed_mps : ndarray, shape (R, S)
        age_s : ndarray, shape (R, S)
            ``inf`` where nothing was received.
        valid : ndarray of bool, shape (R, S)
        """
        has = self.has_position
        # t_position_s is -inf where nothing was received: the age is inf there
        age = np.maximum(t_s - self.t_position_s, 0.0)
        valid = age <= max_age_s + AGE_EPS_S
        valid &= self.usable()
        if dead_reckoning:
            pos = self.position_m + self.velocity_mps * np.where(has, age, 0.0)[..., None]
        else:
            pos = self.position_m.copy()
        orientation, speed, _ = self.derived()
        return pos, orientation.copy(), speed.copy(), age, valid

    def usable(self) -> BoolArray:
        """Slots with a position report that are not the receiver's own, (R, S), cached
        per version (do not modify)."""
        if self._usable_cache is None or self._usable_cache[0] != self.version:
            self._usable_cache = (self.version, self.has_position & ~self._own)
        return self._usable_cache[1]

    def derived(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What the tracks say of direction and speed, cached per version (read-only).

        Returns
        -------
        orientation_rad : ndarray, shape (R, S, 3)
            (bank, elevation, azimuth) [rad].
        speed_mps : ndarray, shape (R, S)
            Signed speed [m/s].
        velocity_mps : ndarray, shape (R, S, 3)
            ``speed * J(elevation, azimuth)`` [m/s], NED: the velocity a planner
            reads off the track (computed once per stored report, not per tick).
        """
        if self._derived is not None and self._derived[0] == self.version:
            return self._derived[1], self._derived[2], self._derived[3]
        # two compiled passes (track_kernel) around numpy's arctan2 (its bits): the same
        # values as the numpy expressions of the docstring's rule, element by element
        shape = self.has_attitude.shape
        speed, backwards = np.empty(shape), np.empty(shape, dtype=bool)
        d, horizontal, up = np.empty((*shape, 3)), np.empty(shape), np.empty(shape)
        att, has_att = self.attitude_rad, self.has_attitude
        derived_directions(self.velocity_mps, att, has_att, speed, backwards, d, horizontal, up)
        elevation = np.arctan2(up, horizontal)
        azimuth = np.arctan2(d[..., 1], d[..., 0])
        orientation, signed_speed, velocity = np.empty((*shape, 3)), np.empty(shape), d
        derived_tracks(
            speed, backwards, elevation, azimuth, att, has_att, orientation, signed_speed, velocity
        )
        for shared in (orientation, signed_speed, velocity):  # every table of this version
            shared.flags.writeable = False
        self._derived = (self.version, orientation, signed_speed, velocity)
        return orientation, signed_speed, velocity
