"""MAVLink 2 surveillance: the planner sees only what arrived over the channel.

Where it sits: the simulation calls :meth:`MavlinkSurveillance.update` on
every physics tick and :meth:`MavlinkSurveillance.tracks` on every planner
tick (surveillance kind ``"mavlink"``, in-memory transport).

One broadcast instant (every ``physics_hz / rate_hz`` ticks):

1. every active aircraft adds its navigation noise (per sender, see
   :mod:`atm_dnf.surveillance.channel`) to its true state and encodes one
   datagram (ATTITUDE + ADSB_VEHICLE or GLOBAL_POSITION_INT, signed if the
   scenario signs) with its own pymavlink ``MAVLink`` object (system id =
   agent index + 1);
2. the datagram is **decoded once** for all receivers by the one receive
   path (:class:`atm_dnf.surveillance.receiver.Receiver`: parse, CRC,
   signature verification, geodesy);
3. the channel decides the fate of every link; each delivered copy is queued
   for its arrival time;
4. at arrival, the receiver applies its own replay rule to the verified
   packets and stores the rest in its row of the
   :class:`~atm_dnf.surveillance.report_store.ReportStore` (counted, refusals
   reported as events: all in the Receiver).

The common case, unsigned and without jitter (the defaults), takes one array
path through steps 1-4: every sender's packets are packed at once as arrays
(:mod:`~atm_dnf.surveillance.packet_arrays`, the bytes pymavlink packs), the
whole broadcast instant is decoded into one
:class:`~atm_dnf.surveillance.fleet_broadcast.FleetBroadcast` (pymavlink's tables read
the payloads without building message objects), travels as one queue entry
with its (sender, receiver) delivery mask, and is stored at every receiver in
one vectorised update. Anything unusual (a packet that is not plain, a
mismatched identity) falls back to the general path; the results are the
same (tested against ``decode_per_receiver=True``).

Because verification and decoding are stateless and the replay rule is per
receiver, this equals parsing every copy with a separate pymavlink decoder per
receiver (``decode_per_receiver=True``, kept as the reference and tested
against the shared path).

Intruders (:mod:`atm_dnf.surveillance.intruders`) transmit through the same
channel (their delay is the channel's :meth:`~ChannelModel.intruder_delay_s`)
and the same receive path. Every packet transmitted, and a HEARTBEAT per
aircraft at 1 Hz that goes to no receiver, is recorded in the
:class:`~atm_dnf.surveillance.traffic_log.TrafficLog` (``traffic.tlog``,
:meth:`tlog_bytes`).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from atm_dnf.errors import InputError, problem
from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import Scenario, SurveillanceSettings
from atm_dnf.state import BoolArray, FleetState, FloatArray
from atm_dnf.surveillance.channel import (
    BLOCKED,
    DELIVERED,
    LOST,
    NOT_LISTENING,
    OUT_OF_RANGE,
    ChannelModel,
)
from atm_dnf.surveillance.codec import (
    POSITION_MESSAGES,
    Broadcaster,
    Datagram,
    Identity,
    StateUpdate,
    position_quantisation_bound_m,
)
from atm_dnf.surveillance.fleet_broadcast import FleetBroadcast
from atm_dnf.surveillance.heartbeat import HEARTBEAT_HZ, HeartbeatBeacon
from atm_dnf.surveillance.intruders import Intruder
from atm_dnf.surveillance.receiver import Decoded, Receiver
from atm_dnf.surveillance.report_store import ReportStore
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S, key_from_passphrase
from atm_dnf.surveillance.tracks import LinkStatistics, Surveillance, SurveillanceEvent, TrackTable
from atm_dnf.surveillance.traffic_log import PacketSink, TrafficLog

MAX_FLEET = 199  # system ids 1..199 for the fleet; 200..255 left to other transmitters
ARRIVAL_EPS_S = 1e-9  # [s] a copy due at t is delivered at the tick whose time is t
_DROPPED_CODE = np.isin(np.arange(NOT_LISTENING + 1), [LOST, OUT_OF_RANGE, BLOCKED])
_DROPPED_CODE.flags.writeable = False  # by fate code: the copy was dropped on the way


@dataclass
class _Transmission:
    """One datagram on the air, decoded once."""

    decoded: Decoded
    intruder: int | None  # index into the intruder list, None for the fleet

    @property
    def datagram(self) -> Datagram:
        return self.decoded.datagram

    @property
    def n_packets(self) -> int:
        return self.decoded.n_packets


@dataclass
class _FleetCopies:
    """The copies of one fleet broadcast instant that arrive together, decoded once."""

    fleet: FleetBroadcast
    to: BoolArray  # (M, N): [m, i] receiver i gets the m-th datagram


@dataclass
class _Counters:
    sent_by_intruders: int = 0
    spoofed_accepted: int = 0
    spoofed_rejected: int = 0
    saturated_broadcasts: int = 0
    events_dropped: int = 0
    extra: dict[str, int] = field(default_factory=dict)


class MavlinkSurveillance(Surveillance):
    """Tracks decoded from MAVLink 2 broadcasts over a modelled channel.

    Parameters
    ----------
    settings : SurveillanceSettings
        Message type, rates, channel, signing, intruders.
    agent_ids : sequence of str, length N
        Aircraft names (callsigns); index k has system id k + 1.
    radius_m : ndarray, shape (N,)
        Protected radii [m] (registry data, not transmitted).
    frame : LocalFrame
        Scenario NED frame (geodetic origin).
    physics_hz : int
        Physics rate [Hz]; ``rate_hz`` must divide it.
    seed : int
        Seed of the channel's generators (``scenario.simulation.seed``).
    link_mask : ndarray of bool, shape (N, N), optional
        ``[j, i]`` False blocks every message from j to i.
    decode_per_receiver : bool
        Reference mode: every receiver parses its own copy with its own
        pymavlink decoder (slow; for tests).
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s] (tlog time stamps, signing clock).
    max_events : int
        Events kept between two :meth:`drain_events` calls; more are counted.
    traffic_sink : PacketSink or None
        Also gets every packet recorded for the tlog, as it is transmitted
        (a live stream to a ground station); cannot change the run.
    """

    def __init__(
        self,
        settings: SurveillanceSettings,
        *,
        agent_ids: Sequence[str],
        radius_m: FloatArray,
        frame: LocalFrame,
        physics_hz: int,
        seed: int = 0,
        link_mask: BoolArray | None = None,
        decode_per_receiver: bool = False,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
        max_events: int = 10_000,
        traffic_sink: PacketSink | None = None,
    ) -> None:
        self.settings = settings
        self.agent_ids = tuple(agent_ids)
        n = len(self.agent_ids)
        if not 1 <= n <= MAX_FLEET:
            raise ValueError(
                f"agents: MAVLink surveillance supports 1..{MAX_FLEET} aircraft, got {n}"
            )
        if settings.message not in POSITION_MESSAGES:
            raise ValueError(
                f"message: expected one of {POSITION_MESSAGES}, got {settings.message!r}"
            )
        period = physics_hz / settings.rate_hz
        if not (settings.rate_hz > 0 and abs(period - round(period)) < 1e-9 and round(period) >= 1):
            raise ValueError(f"rate_hz {settings.rate_hz} does not divide physics_hz {physics_hz}")
        self.n_agents = n
        self.radius_m = np.asarray(radius_m, dtype=float)
        self.frame = frame
        self.physics_hz = int(physics_hz)
        self.period_ticks = round(period)
        self._heartbeat_every = self.physics_hz // HEARTBEAT_HZ  # ticks between heartbeats
        self.seed = int(seed)
        self.link_mask = None if link_mask is None else np.asarray(link_mask, dtype=bool).copy()
        self.decode_per_receiver = decode_per_receiver
        self.epoch_unix_s = float(epoch_unix_s)
        self.max_events = int(max_events)
        self.traffic_sink = traffic_sink
        self.key = key_from_passphrase(settings.key_passphrase) if settings.signing else None
        self.identities = [
            Identity.for_aircraft(k + 1, name) for k, name in enumerate(self.agent_ids)
        ]
        ghost_ids = {s.system_id for s in settings.intruders if s.kind == "ghost"}
        self.n_foreign = len(ghost_ids)
        self._radius_table = np.broadcast_to(
            np.concatenate([self.radius_m, np.full(self.n_foreign, float(np.max(self.radius_m)))])[
                None, :
            ],
            (n, n + self.n_foreign),
        ).copy()
        self._radius_table.flags.writeable = False
        self._init_state()

    @classmethod
    def from_scenario(cls, scenario: Scenario, **kwargs: Any) -> MavlinkSurveillance:
        """Build from a validated scenario (keyword arguments as for the constructor).

        Raises
        ------
        InputError
            For MAVLink-specific problems, and for ``transport = "udp"``: that
            runs one process per aircraft (:func:`atm_dnf.transport.coordinator.run_udp`,
            which ``atm-dnf run`` calls), never inside one Simulation.
        """
        problems = _check_scenario(scenario)
        if scenario.surveillance.transport != "memory":
            problems.append(
                problem(
                    scenario.source or "<scenario>",
                    "surveillance.transport",
                    '"memory" for an in-process Simulation ("udp" runs through atm-dnf run)',
                    scenario.surveillance.transport,
                )
            )
        if problems:
            raise InputError(problems)
        w = scenario.world
        return cls(
            scenario.surveillance,
            agent_ids=[a.id for a in scenario.agents],
            radius_m=np.array([a.radius_m for a in scenario.agents], dtype=float),
            frame=LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m),
            physics_hz=scenario.simulation.physics_hz,
            seed=scenario.simulation.seed,
            **kwargs,
        )

    # --- state -------------------------------------------------------------------------

    def _init_state(self) -> None:
        n = self.n_agents
        s = self.settings
        self.channel = ChannelModel(s, n, self.seed, self.link_mask)
        self.broadcaster = Broadcaster(
            self.identities, self.frame, s.message, key=self.key, epoch_unix_s=self.epoch_unix_s
        )
        self.beacon = HeartbeatBeacon(self.identities, key=self.key, epoch_unix_s=self.epoch_unix_s)
        self.intruders = [
            Intruder.build(
                spec,
                agent_ids=self.agent_ids,
                frame=self.frame,
                message=s.message,
                physics_hz=self.physics_hz,
                epoch_unix_s=self.epoch_unix_s,
            )
            for spec in s.intruders
        ]
        # divides every period: a tick it does not divide is a multiple of none (nothing due)
        self._due_every = math.gcd(
            self._heartbeat_every, self.period_ticks, *(i.period_ticks for i in self.intruders)
        )
        self.store = ReportStore(
            [ident.system_id for ident in self.identities], range(n), self.n_foreign
        )
        self.receiver = Receiver(
            self.store,
            self.frame,
            self.key,
            on_event=self._event,
            slot_name=self._slot_name,
            decode_per_receiver=self.decode_per_receiver,
        )
        self._queue: list[tuple[float, int, tuple[int, ...], _Transmission | _FleetCopies]] = []
        self._seq = itertools.count()
        self._sent = np.zeros(n, dtype=np.int64)  # packets broadcast by each aircraft
        self._dropped = np.zeros(n, dtype=np.int64)  # packets lost on the way to each receiver
        self._events: list[SurveillanceEvent] = []
        self._counters = _Counters()
        self.traffic = TrafficLog(self.epoch_unix_s, self.traffic_sink)
        self._active_seen: BoolArray = np.ones(n, dtype=bool)  # truth.active, last update
        self._listening_now: BoolArray | None = None
        self._last_tick: int | None = None
        self._spoof_seen: set[tuple[int, int]] = set()
        self._saturation_seen: set[int] = set()

    def reset(self, truth: FleetState, t_s: float) -> None:
        """Forget everything and make the first broadcast at ``t_s`` [s]."""
        if truth.n_agents != self.n_agents:
            raise ValueError(f"truth: expected {self.n_agents} aircraft, got {truth.n_agents}")
        self._init_state()
        tick = round(t_s * self.physics_hz)
        self.update(tick, t_s, truth)

    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        """Broadcast if due at physics tick ``tick`` and deliver what has arrived by ``t_s``."""
        if tick != self._last_tick:
            self._last_tick = tick
            self._active_seen, self._listening_now = truth.active, None  # copied when used
            if tick % self._due_every == 0:  # else nothing is due (most ticks)
                self._transmit_due(tick, t_s, truth)
        q = self._queue
        if q and q[0][0] <= t_s + ARRIVAL_EPS_S:  # most ticks: nothing has arrived
            self._deliver_until(t_s)

    def _transmit_due(self, tick: int, t_s: float, truth: FleetState) -> None:
        """Heartbeats, the fleet's broadcast and the intruders' transmissions due at ``tick``."""
        if tick % self._heartbeat_every == 0:
            self.traffic.record(t_s, self.beacon.encode(t_s, np.flatnonzero(truth.active).tolist()))
        if tick % self.period_ticks == 0:
            self._broadcast(t_s, truth)
        for k, intruder in enumerate(self.intruders):
            if intruder.due(tick, t_s):
                self._transmit_intruder(k, intruder, t_s, truth)

    @property
    def _listening(self) -> BoolArray:
        """Aircraft listening now, shape (N,): the active mask of the last :meth:`update`
        (copied on its first use at a tick; most ticks never use it)."""
        if self._listening_now is None:
            self._listening_now = self._active_seen.copy()
        return self._listening_now

    def tracks(self, t_s: float) -> TrackTable:
        """Track table at ``t_s`` [s], shape (N, N + G): dead-reckoned if configured."""
        self._deliver_until(t_s)
        s = self.settings
        rows = self.receiver.track_rows(
            t_s, self._listening, dead_reckoning=s.dead_reckoning, max_age_s=s.max_age_s
        )
        return rows.table(self._radius_table)  # read-only, shared by every table

    # --- transmit ---------------------------------------------------------------------

    def _broadcast(self, t_s: float, truth: FleetState) -> None:
        pos_err, vel_err = self.channel.sender_noise()
        sending = truth.active.copy()
        fate = self.channel.fate(truth.position_m, sending, truth.active)
        senders = np.flatnonzero(sending)
        if senders.size == 0:
            return
        rates = truth.body_rates()
        if len(senders) == self.n_agents:  # everyone (the rows themselves: the same values)
            position, velocity = truth.position_m + pos_err, truth.velocity_mps + vel_err
            attitude = truth.orientation_rad
        else:
            position = truth.position_m[senders] + pos_err[senders]
            velocity = truth.velocity_mps[senders] + vel_err[senders]
            attitude = truth.orientation_rad[senders]
            rates = None if rates is None else rates[senders]
        datagrams = self.broadcaster.encode(
            t_s, senders.tolist(), position, velocity, attitude, rates
        )
        no_jitter = self.settings.jitter_s == 0.0
        # The same copies arrive together when nothing jitters: one queue entry for all.
        decoded = self.receiver.decode_fleet(datagrams) if no_jitter else None
        code = fate.code
        lost = _DROPPED_CODE[code]  # (N, N): lost, out of range or blocked
        n_packets = np.zeros(len(code), dtype=np.int64)
        n_packets[senders] = [len(d.packets) for d in datagrams]
        self._dropped += n_packets @ lost
        self._sent += n_packets
        self.traffic.record(t_s, [p for d in datagrams for p in d.packets])
        for j, d in zip(senders.tolist(), datagrams, strict=True):
            if d.saturated:
                self._counters.saturated_broadcasts += 1
                if j not in self._saturation_seen:
                    self._saturation_seen.add(j)
                    self._event(
                        t_s, j, "field_saturated", "a field of its broadcast hit its range limit"
                    )
        if isinstance(decoded, FleetBroadcast):
            to_mask = code[senders] == DELIVERED  # (M, N)
            if to_mask.any():
                arrival = t_s + float(fate.delay_s[senders][to_mask][0])
                self._push(arrival, (), _FleetCopies(decoded, to_mask))
            return
        if decoded is None:
            decoded = self.receiver.decode(datagrams)
        transmissions = [_Transmission(d, None) for d in decoded]
        delivered = (code == DELIVERED).tolist()
        delay_rows = fate.delay_s.tolist()
        for j, tx in zip(senders.tolist(), transmissions, strict=True):
            to = [i for i, ok in enumerate(delivered[j]) if ok]
            if not to:
                continue
            # copies arriving together travel as one queue entry (same order per receiver)
            if no_jitter:
                self._push(t_s + delay_rows[j][to[0]], tuple(to), tx)
                continue
            groups: dict[float, list[int]] = {}
            for i in to:
                groups.setdefault(delay_rows[j][i], []).append(i)
            for delay in sorted(groups):
                self._push(t_s + delay, tuple(groups[delay]), tx)

    def _transmit_intruder(self, k: int, intruder: Intruder, t_s: float, truth: FleetState) -> None:
        datagram = intruder.transmit(t_s, truth)
        self.traffic.record(t_s, datagram.packets)
        self._counters.sent_by_intruders += len(datagram.packets)
        tx = _Transmission(self.receiver.decode([datagram])[0], k)
        listening = tuple(int(i) for i in np.flatnonzero(self._listening))
        if listening:
            self._push(t_s + self.channel.intruder_delay_s(), listening, tx)

    def _push(
        self, arrival_s: float, receivers: tuple[int, ...], tx: _Transmission | _FleetCopies
    ) -> None:
        heapq.heappush(self._queue, (arrival_s, next(self._seq), receivers, tx))

    # --- receive ----------------------------------------------------------------------

    def _deliver_until(self, t_s: float) -> None:
        """Deliver every queued copy due by ``t_s``, in (arrival, send order) order.

        Ordinary fleet datagrams are collected and stored with one vectorised
        call (each sender at most once per call, so order does not matter
        there); everything else is handled copy by copy, after a flush.
        """
        q = self._queue
        if not q or q[0][0] > t_s + ARRIVAL_EPS_S:  # most ticks: nothing has arrived
            return
        batch: list[tuple[np.ndarray, int, StateUpdate]] = []
        senders: set[int] = set()
        now = self._listening
        listening_now = now.tolist()
        while q and q[0][0] <= t_s + ARRIVAL_EPS_S:
            _, _, receivers, tx = heapq.heappop(q)
            if isinstance(tx, _FleetCopies):
                self._flush(batch, senders)
                self.receiver.receive_fleet(tx.fleet, tx.to & now[None, :])
                continue
            listening = [r for r in receivers if listening_now[r]]
            if not listening:
                continue
            k = self.store.fleet_slot(tx.datagram.system_id)
            if k is None or k in senders:
                self._flush(batch, senders)
            if (
                self.decode_per_receiver
                or tx.intruder is not None
                or len(listening) == 1
                or k is None
            ):
                for r in listening:
                    self._receive(r, tx, t_s)
                continue
            for rr, slot, update in self.receiver.plan_group(listening, tx.decoded, t_s):
                if slot in senders:
                    self._flush(batch, senders)
                batch.append((rr, slot, update))
                senders.add(slot)
        self._flush(batch, senders)

    def _flush(self, batch: list[tuple[np.ndarray, int, StateUpdate]], senders: set[int]) -> None:
        self.receiver.apply_plan(batch)
        batch.clear()
        senders.clear()

    def _receive(self, r: int, tx: _Transmission, t_s: float) -> None:
        """Receiver ``r`` processes its copy of ``tx`` at time ``t_s``; spoofs are counted."""
        got = self.receiver.receive(r, tx.decoded, t_s)
        if tx.intruder is None:
            return
        if got.accepted > 0:
            self._counters.spoofed_accepted += got.accepted
            key = (r, tx.intruder)
            if key not in self._spoof_seen:
                self._spoof_seen.add(key)
                intruder = self.intruders[tx.intruder]
                self._event(
                    t_s,
                    r,
                    "spoof_accepted",
                    f"{intruder.spec.kind} intruder {tx.intruder} (system id "
                    f"{intruder.identity.system_id}) accepted",
                )
        self._counters.spoofed_rejected += got.rejected

    def inject(self, receiver: int, data: bytes, t_s: float) -> None:
        """Hand raw bytes to ``receiver`` now, as if they had just arrived over the air
        (fuzzing, replaying recorded traffic). Never raises on garbage."""
        self._receive(receiver, _Transmission(self.receiver.decode_bytes(data), None), t_s)

    def close(self) -> None:
        """Close the traffic sink, if any."""
        if self.traffic_sink is not None:
            self.traffic_sink.close()

    # --- reporting --------------------------------------------------------------------

    def _slot_name(self, receiver: int, slot: int) -> str:
        if slot < self.n_agents:
            return self.agent_ids[slot]
        sysid = int(self.store.foreign_ids[receiver, slot - self.n_agents])
        return f"unregistered system id {sysid}"

    def _event(self, t_s: float, agent: int, kind: str, detail: str) -> None:
        if len(self._events) >= self.max_events:
            self._counters.events_dropped += 1
            return
        self._events.append(SurveillanceEvent(float(t_s), agent, kind, detail))

    def statistics(self) -> list[LinkStatistics]:
        """Per aircraft: packets sent by it; delivered/dropped/rejected addressed to it;
        mean age of its valid tracks at the planner ticks."""
        rx = self.receiver
        return [
            LinkStatistics(
                sent=int(self._sent[i]),
                delivered=int(rx.delivered[i]),
                dropped=int(self._dropped[i]),
                rejected=int(rx.rejected[i]),
                track_age_sum_s=float(rx.track_age_sum_s[i]),
                track_age_samples=int(rx.track_age_samples[i]),
            )
            for i in range(self.n_agents)
        ]

    def drain_events(self) -> list[SurveillanceEvent]:
        """Events since the last call (rejections, expired tracks, accepted spoofs,
        saturated fields), oldest first."""
        if not self._events and not self._counters.events_dropped:
            return []  # most physics ticks
        events, self._events = self._events, []
        if self._counters.events_dropped:
            events.append(
                SurveillanceEvent(
                    events[-1].t_s if events else 0.0,
                    -1,
                    "events_suppressed",
                    f"{self._counters.events_dropped} further events not kept",
                )
            )
            self._counters.events_dropped = 0
        return events

    def tlog_bytes(self) -> bytes:
        """Every packet transmitted so far (fleet, heartbeats, intruders) in .tlog
        format: ``[uint64 big-endian UNIX time in us][raw packet]`` per packet."""
        return self.traffic.to_bytes()

    def write_tlog(self, path: str | Path) -> Path:
        """Write :meth:`tlog_bytes` to ``path`` (``traffic.tlog``; what today's run
        folder calls, until it writes :meth:`tlog_bytes` itself)."""
        out = Path(path)
        out.write_bytes(self.tlog_bytes())
        return out

    def describe(self) -> dict[str, Any]:
        """Settings and totals for the run manifest."""
        s = self.settings
        bound = position_quantisation_bound_m(self.frame.lat0_deg)
        return {
            "kind": "mavlink",
            "transport": "memory",
            "message": s.message,
            "rate_hz": s.rate_hz,
            "signing": s.signing,
            "noise": "per sender",
            "position_quantisation_bound_m": [float(b) for b in bound],
            "intruders": len(self.intruders),
            "packets_sent_by_intruders": self._counters.sent_by_intruders,
            "spoofed_packets_accepted": self._counters.spoofed_accepted,
            "spoofed_packets_rejected": self._counters.spoofed_rejected,
            "saturated_broadcasts": self._counters.saturated_broadcasts,
            "heartbeat_hz": HEARTBEAT_HZ,
            "tlog_bytes": len(self.traffic),
        }


def _check_scenario(scenario: Scenario) -> list[str]:
    """MAVLink-specific problems the generic loader cannot know about."""
    src = scenario.source or "<scenario>"
    s = scenario.surveillance
    out: list[str] = []
    n = scenario.n_agents
    if n > MAX_FLEET:
        out.append(
            problem(src, "agents", f"at most {MAX_FLEET} aircraft with MAVLink surveillance", n)
        )
    ids = [a.id for a in scenario.agents]
    for k, spec in enumerate(s.intruders):
        key = f"surveillance.intruders[{k}]"
        if spec.kind == "ghost" and 1 <= spec.system_id <= n:
            out.append(
                problem(
                    src,
                    f"{key}.system_id",
                    f"a system id outside the fleet's 1..{n}",
                    spec.system_id,
                )
            )
        if spec.kind == "ghost" and not 1 <= spec.system_id <= 255:
            out.append(problem(src, f"{key}.system_id", "1..255", spec.system_id))
        if spec.kind == "false_position" and spec.target not in ids:
            out.append(problem(src, f"{key}.target", f"one of the agent ids {ids}", spec.target))
        if spec.kind not in ("ghost", "false_position"):
            out.append(problem(src, f"{key}.kind", '"ghost" or "false_position"', spec.kind))
    return out
