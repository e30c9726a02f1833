"""The one MAVLink receive path: bytes in, accepted reports stored, the rest counted.

Where it sits: every MAVLink surveillance keeps one :class:`Receiver` for its
R receiving aircraft: :class:`~atm_dnf.surveillance.mavlink_surveillance.MavlinkSurveillance`
(in memory, R = N), each aircraft process of the UDP transport
(:class:`~atm_dnf.transport.link.WorkerLink`, R = 1) and the replay of a
recorded tlog (:class:`~atm_dnf.surveillance.replay.TlogReplay`, R = N). What
happens to a datagram is decided here and nowhere else:

1. **decode** (:meth:`Receiver.decode`): parse, CRC, signature verification
   with the scenario key (no timestamp rule) and geodesy, once per datagram
   for all receivers; raw bytes go through the byte-stream parser. A plain,
   unsigned fleet broadcast instant is decoded into arrays instead
   (:meth:`Receiver.decode_fleet`) and stored at all receivers at once
   (:meth:`Receiver.receive_fleet`);
2. **signing check** per receiver (:meth:`Receiver.receive`): its own replay
   rule (:class:`~atm_dnf.surveillance.signing.ReplayGuard`) on the signed
   reports;
3. **report store**: the reports that pass are merged per sender and stored
   in the receiver's row of the :class:`~atm_dnf.surveillance.report_store.ReportStore`,
   which may still refuse them (own system id, identity mismatch, no free
   slot);
4. **counters and events**: ``delivered[r]`` counts the accepted reports,
   ``rejected[r]`` the refused packets; every refusal is an event
   ``rejected_<reason>``;
5. **track rows** (:meth:`Receiver.track_rows`): the store's tracks at a
   planner tick, with the age statistics and ``track_expired`` events.

The reference mode ``decode_per_receiver=True`` parses every copy with a
separate pymavlink decoder per receiver (guard inside the decoder); it gives
the same tracks and counts and is kept to test the shared path against.

Sending (encoding, the channel, ``sent``/``dropped``) and the ``traffic.tlog``
(:mod:`atm_dnf.surveillance.traffic_log`) are not receiving and live elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from atm_dnf.geodesy import LocalFrame
from atm_dnf.state import BoolArray, FloatArray
from atm_dnf.surveillance.codec import (
    Datagram,
    NedMap,
    Report,
    StateUpdate,
    interpret,
    merge_reports,
)
from atm_dnf.surveillance.fleet_broadcast import FleetBroadcast, unpack_fleet
from atm_dnf.surveillance.report_store import AGE_EPS_S, ReportStore
from atm_dnf.surveillance.signing import REPLAY, Rejection, ReplayGuard, SecureMAVLink
from atm_dnf.surveillance.track_kernel import track_arrays
from atm_dnf.surveillance.tracks import TrackTable

EventSink = Callable[[float, int, str, str], None]  # (t_s, receiver, kind, detail)
GroupPlan = list[tuple[np.ndarray, int, StateUpdate]]  # (receivers, fleet slot, update)


@dataclass(frozen=True)
class Decoded:
    """One datagram after the shared decode: what it says, and what failed.

    Attributes
    ----------
    datagram : Datagram
        The bytes as they travelled.
    reports : list of Report
        Verified position and attitude reports, in packet order (empty in the
        per-receiver reference mode, which decodes at each receiver).
    rejections : list of Rejection
        Packets refused by every receiver alike (malformed, unsigned, bad
        signature).
    """

    datagram: Datagram
    reports: list[Report]
    rejections: list[Rejection]

    @property
    def n_packets(self) -> int:
        """Packets in the datagram."""
        return len(self.datagram.packets)


@dataclass(frozen=True)
class Reception:
    """What one receiver made of one datagram.

    Attributes
    ----------
    accepted : int
        Reports stored.
    rejected : int
        Packets refused.
    """

    accepted: int
    rejected: int


@dataclass(frozen=True)
class TrackRows:
    """The store's tracks of R receivers over S sender slots at one instant.

    Attributes
    ----------
    position_m, orientation_rad : ndarray, shape (R, S, 3)
    speed_mps, age_s : ndarray, shape (R, S)
    valid : ndarray of bool, shape (R, S)
    velocity_mps : ndarray, shape (R, S, 3), or None
        ``speed * J(elevation, azimuth)`` of every track [m/s] (the store's cached
        values), None to have it computed when needed.
    """

    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: FloatArray
    age_s: FloatArray
    valid: BoolArray
    velocity_mps: FloatArray | None = None

    def table(self, radius_m: FloatArray, columns: Any = slice(None)) -> TrackTable:
        """These rows as the planner's TrackTable, keeping the sender slots ``columns``.

        Parameters
        ----------
        radius_m : ndarray, shape (R, S') or (1, S')
            Protected radius of each kept slot [m].
        columns : slice or index array
            The sender slots kept (all by default).
        """
        c = columns
        if isinstance(c, slice) and c == slice(None):  # every slot: the arrays themselves
            return TrackTable(
                self.position_m,
                self.orientation_rad,
                self.speed_mps,
                radius_m,
                self.age_s,
                self.valid,
                self.velocity_mps,
            )
        return TrackTable(
            self.position_m[:, c],
            self.orientation_rad[:, c],
            self.speed_mps[:, c],
            radius_m,
            self.age_s[:, c],
            self.valid[:, c],
            None if self.velocity_mps is None else self.velocity_mps[:, c],
        )


class Receiver:
    """Decode, signing check, report store, counters and events for R receivers.

    Parameters
    ----------
    store : ReportStore
        One row per receiver.
    frame : LocalFrame
        Scenario NED frame (geodesy of the decoded positions).
    key : bytes or None
        Scenario signing key; None accepts unsigned packets.
    on_event : callable(t_s, receiver, kind, detail)
        Where rejection and expiry events go.
    slot_name : callable(receiver, slot) -> str
        Name of the sender in a slot (for ``track_expired`` events).
    decode_per_receiver : bool
        Reference mode: a pymavlink decoder per receiver parses every copy.
    """

    def __init__(
        self,
        store: ReportStore,
        frame: LocalFrame,
        key: bytes | None,
        *,
        on_event: EventSink,
        slot_name: Callable[[int, int], str],
        decode_per_receiver: bool = False,
    ) -> None:
        r = store.n_receivers
        self.store = store
        self.frame = frame
        self._to_ned = NedMap(frame)  # the frame's map with its constants computed once
        self.key = key
        self.on_event = on_event
        self.slot_name = slot_name
        self.decode_per_receiver = decode_per_receiver
        self._verifier = SecureMAVLink(key=key, guard=None)
        self._guards = [ReplayGuard() for _ in range(r)] if key is not None else None
        self._decoders = (
            [SecureMAVLink(key=key, guard=ReplayGuard()) for _ in range(r)]
            if decode_per_receiver
            else []
        )
        self.delivered = np.zeros(r, dtype=np.int64)  # reports stored per receiver
        self.rejected = np.zeros(r, dtype=np.int64)  # packets refused per receiver
        self.track_age_sum_s = np.zeros(r)  # [s] sum of valid track ages at the planner ticks
        self.track_age_samples = np.zeros(r, dtype=np.int64)
        self._prev_valid = np.zeros((r, store.n_slots), dtype=bool)
        self._fleet_slots: dict[bytes, np.ndarray] = {}  # fleet slots of the last senders

    # --- 1. decode --------------------------------------------------------------------

    def decode(self, datagrams: Sequence[Datagram], *, as_stream: bool = False) -> list[Decoded]:
        """Verify and decode datagrams once for all receivers.

        Datagrams built by a sender keep their packet boundaries; raw bytes
        (``as_stream``: off a socket, out of a file, garbage) go through the
        byte-stream parser. In the reference mode nothing is decoded here.
        """
        if self.decode_per_receiver:
            return [Decoded(d, [], []) for d in datagrams]
        if as_stream:
            parsed = [self._verifier.parse_datagram(d.data) for d in datagrams]
        else:
            parsed = [self._verifier.decode_packets(d.packets) for d in datagrams]
        reports, bad = interpret([p[0] for p in parsed], self._to_ned)
        return [Decoded(d, reports[k], parsed[k][1] + bad[k]) for k, d in enumerate(datagrams)]

    def decode_fleet(self, datagrams: Sequence[Datagram]) -> FleetBroadcast | list[Decoded]:
        """:meth:`decode` of one fleet broadcast instant, as arrays where that is exact.

        Returns a :class:`~atm_dnf.surveillance.fleet_broadcast.FleetBroadcast` when no key is
        set (no replay rule to apply per receiver), every packet verifies and every
        datagram is a plain ATTITUDE + position message of its sender (each receiver
        would then store exactly these values); otherwise the :class:`Decoded`
        datagrams of the general path.
        """
        if self.decode_per_receiver or self.key is not None:
            return self.decode(datagrams)
        fleet = unpack_fleet([d.packets for d in datagrams], self._to_ned)
        if fleet is not None and self._plain_fleet(fleet, datagrams):
            return fleet
        return self.decode(datagrams)

    def _plain_fleet(self, fleet: FleetBroadcast, datagrams: Sequence[Datagram]) -> bool:
        """Every datagram says what its own fleet sender is (system id and ICAO address)."""
        if not np.array_equal(fleet.system_id, [d.system_id for d in datagrams]):
            return False
        slots, icao = self.store.fleet_slots(fleet.system_id)
        return bool((slots >= 0).all() and ((fleet.icao < 0) | (fleet.icao == icao)).all())

    def receive_fleet(self, fleet: FleetBroadcast, to: BoolArray) -> None:
        """Every receiver takes its copies of a plain fleet broadcast at once.

        Parameters
        ----------
        fleet : FleetBroadcast
            M datagrams (from :meth:`decode_fleet`).
        to : ndarray of bool, shape (M, R)
            ``[m, r]``: receiver r gets datagram m (never its own).
        """
        self.delivered += FleetBroadcast.REPORTS_PER_DATAGRAM * to.sum(axis=0)
        key = fleet.system_id.tobytes()
        slots = self._fleet_slots.get(key)
        if slots is None:  # the same senders at most broadcasts: their slots are kept
            slots = self.store.fleet_slots(fleet.system_id)[0]
            self._fleet_slots = {key: slots}
        self.store.apply_fleet_arrays(slots, fleet, to)

    def decode_bytes(self, data: bytes) -> Decoded:
        """:meth:`decode` of raw bytes (one datagram off the air; never raises)."""
        return self.decode([Datagram(0, (bytes(data),), False)], as_stream=True)[0]

    # --- 2-4. one receiver ------------------------------------------------------------

    def reports_for(self, r: int, decoded: Decoded) -> tuple[list[Report], list[Rejection]]:
        """The reports receiver ``r`` accepts of ``decoded`` after its replay rule, and
        every packet it refuses."""
        if self.decode_per_receiver:
            messages, rejections = self._decoders[r].parse_datagram(decoded.datagram.data)
            reports_b, bad = interpret([messages], self._to_ned)
            return reports_b[0], rejections + bad[0]
        guard = self._guards[r] if self._guards is not None else None
        return apply_replay_rule(guard, decoded.reports, decoded.rejections)

    def receive(self, r: int, decoded: Decoded, t_s: float) -> Reception:
        """Receiver ``r`` takes its copy of ``decoded`` at time ``t_s`` [s]."""
        reports, rejections = self.reports_for(r, decoded)
        return self.store_reports(r, reports, rejections, t_s)

    def store_reports(
        self, r: int, reports: list[Report], rejections: list[Rejection], t_s: float
    ) -> Reception:
        """Store what receiver ``r`` accepted; count and report the rest."""
        accepted = len(reports)
        for u in merge_reports(reports, t_s):
            reason = self.store.apply(r, u)
            if reason is not None:
                n_packets = sum(1 for rep in reports if rep.system_id == u.system_id)
                accepted -= n_packets
                rejections = [*rejections, *([Rejection(reason, reason, u.system_id)] * n_packets)]
        self.delivered[r] += accepted
        self.rejected[r] += len(rejections)
        for rej in rejections:
            sysid = "?" if rej.system_id is None else str(rej.system_id)
            self.on_event(t_s, r, f"rejected_{rej.reason}", f"system id {sysid}: {rej.detail}")
        return Reception(accepted, len(rejections))

    # --- 2-4. many receivers at once (the fleet's ordinary broadcasts) ------------------

    def plan_group(self, receivers: list[int], decoded: Decoded, t_s: float) -> GroupPlan:
        """:meth:`receive` of one fleet datagram by several receivers, vectorised.

        Merges once and returns (receivers, slot, update) entries for
        :meth:`apply_plan` (counted as delivered now). Receivers whose replay
        rule refuses a packet, and anything unusual, are received one by one
        here and are not in the plan.
        """
        if decoded.rejections or self.decode_per_receiver:
            for r in receivers:
                self.receive(r, decoded, t_s)
            return []
        fast: list[int] = []
        for r in receivers:
            if self._guards is not None:
                kept, rej = apply_replay_rule(self._guards[r], decoded.reports, [])
                if rej:
                    self.store_reports(r, kept, rej, t_s)
                    continue
            fast.append(r)
        if not fast:
            return []
        updates = merge_reports(decoded.reports, t_s)
        store = self.store
        plain = all(
            (k := store.fleet_slot(u.system_id)) is not None
            and k not in fast
            and (u.icao is None or u.icao == store.expected_icao(u.system_id))
            for u in updates
        )
        if not plain:
            for r in fast:
                self.store_reports(r, decoded.reports, [], t_s)
            return []
        rr = np.asarray(fast, dtype=np.int64)
        self.delivered[rr] += len(decoded.reports)
        plan: GroupPlan = []
        for u in updates:
            k = store.fleet_slot(u.system_id)
            assert k is not None
            plan.append((rr, k, u))
        return plan

    def apply_plan(self, plan: GroupPlan) -> None:
        """Store planned updates (each (receiver, slot) at most once)."""
        self.store.apply_fleet_batch(plan)

    # --- 5. tracks ----------------------------------------------------------------------

    def track_rows(
        self, t_s: float, listening: BoolArray, *, dead_reckoning: bool, max_age_s: float
    ) -> TrackRows:
        """Every receiver's tracks at ``t_s`` [s]; counts their ages and reports the
        tracks that expired since the previous call at listening receivers.

        Parameters
        ----------
        listening : ndarray of bool, shape (R,)
            Receivers still flying (only they report expiries).
        """
        store = self.store
        shape = (store.n_receivers, store.n_slots)
        age = np.empty(shape)
        valid = np.empty(shape, dtype=bool)
        pos = np.empty((*shape, 3))
        # Ages, validity and positions at t (what changes between deliveries), and the
        # valid-track counts, in one compiled pass; the same values as store.build.
        expired_any = track_arrays(
            t_s,
            store.t_position_s,
            store.has_position,
            store.usable(),
            store.position_m,
            store.velocity_mps,
            max_age_s + AGE_EPS_S,
            dead_reckoning,
            self._prev_valid,
            age,
            valid,
            pos,
            self.track_age_sum_s,
            self.track_age_samples,
        )
        orient, speed, velocity = store.derived()  # cached per stored report
        if expired_any:  # some track valid before is not now
            expired = self._prev_valid & ~valid & listening[:, None]
            for i, j in zip(*np.nonzero(expired & self.store.has_position), strict=True):
                self.on_event(
                    t_s, int(i), "track_expired", f"track of {self.slot_name(int(i), int(j))}"
                )
        self._prev_valid = valid
        # the derived arrays are read-only and shared by the tables of one store version
        return TrackRows(pos, orient, speed, age, valid, velocity)


def apply_replay_rule(
    guard: ReplayGuard | None, reports: list[Report], rejections: list[Rejection]
) -> tuple[list[Report], list[Rejection]]:
    """Apply one receiver's replay rule to reports decoded by the shared verifier.

    Reports of signed packets pass only if ``guard`` accepts their timestamp
    (with no key there is no guard and every report passes).
    """
    if guard is None:
        return reports, rejections
    kept: list[Report] = []
    out = list(rejections)
    for rep in reports:
        if rep.signature is not None and not guard.accept(*rep.signature):
            out.append(Rejection(REPLAY, "replay packet", rep.system_id))
        else:
            kept.append(rep)
    return kept, out
