"""One aircraft's radio in the UDP transport: MAVLink datagrams out, tracks in.

Where it sits: inside an aircraft's own process (:mod:`atm_dnf.transport.aircraft_process`)
a :class:`WorkerLink` is the :class:`~atm_dnf.surveillance.tracks.Surveillance`
of a one-aircraft :class:`~atm_dnf.run.simulation.Simulation`. It sends its
aircraft's broadcasts to the other processes as UDP datagrams on loopback and
builds the aircraft's single track row from the datagrams it receives, through
the same receive path as the in-memory transport
(:class:`~atm_dnf.surveillance.receiver.Receiver`, one receiver). Nothing but
MAVLink bytes travels between aircraft. It records what it sends, and its
1 Hz HEARTBEAT, in its own tlog (merged by the coordinator) and hands them to
its ground-station stream, if any (``--mavlink-out``).

The clock (lock-step at planner ticks): at every planner tick, before it
returns tracks, the link tells the coordinator over its control pipe
``("at", tick, sent_to, active)`` (``sent_to[j]`` = datagrams sent to
aircraft j so far) and blocks until the coordinator answers
``("go", counts)`` (``counts[j]`` = datagrams aircraft j has sent to this
one so far) or ``("abort", reason)``. The coordinator answers only when every
process has reached the same tick, so all datagrams sent up to that tick are
already in flight; the link reads its socket until the counts are met (a
datagram missing after ``recv_timeout_s`` is counted as dropped).

Channel: every process builds the same seeded
:class:`~atm_dnf.surveillance.channel.ChannelModel`, so all agree on the fate
and latency of every link (common random numbers, identical to the in-memory
transport). A sender sends a datagram only to the receivers whose link
delivers; a receiver knows from the same draws when each one arrives, and
applies arrivals in the in-memory order (arrival time, broadcast, sender).
Differences from the in-memory transport: the range limit is applied by the
receiver to the *reported* position of the sender (the true one is not
known here); intruders and link masks are not supported; ``dropped`` is
counted at the sender (merged by the coordinator).
"""

from __future__ import annotations

import collections
import math
import socket
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import SurveillanceSettings
from atm_dnf.state import FleetState, FloatArray
from atm_dnf.surveillance.channel import BLOCKED, DELIVERED, LOST, ChannelModel
from atm_dnf.surveillance.codec import Broadcaster, Identity
from atm_dnf.surveillance.heartbeat import HeartbeatBeacon, heartbeat_due
from atm_dnf.surveillance.receiver import Receiver
from atm_dnf.surveillance.report_store import ReportStore
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S, key_from_passphrase
from atm_dnf.surveillance.tracks import LinkStatistics, Surveillance, SurveillanceEvent, TrackTable
from atm_dnf.surveillance.traffic_log import PacketSink, TrafficLog

TRANSPORT_ABORT = "transport_abort"  # FlightModelFailure kind that ends a worker's run
MAX_DATAGRAM = 65_535
ARRIVAL_EPS_S = 1e-9


class WorkerLink(Surveillance):
    """The UDP radio and track row of aircraft ``index``.

    Parameters
    ----------
    settings : SurveillanceSettings
        The scenario's surveillance settings (``transport = "udp"``).
    index : int
        This aircraft's index in the fleet (system id ``index + 1``).
    agent_ids : sequence of str, length N
        Registry: names of the fleet (callsigns), in index order.
    radius_m : ndarray, shape (N,)
        Registry: protected radii [m].
    frame : LocalFrame
        Scenario NED frame.
    physics_hz : int
        Physics rate [Hz].
    seed : int
        ``scenario.simulation.seed`` (the shared channel draws).
    sock : socket.socket
        This process's bound UDP socket.
    peers : sequence of (host, port), length N
        Addresses of every process (entry ``index`` is this one).
    conn : Connection
        Control pipe to the coordinator.
    control_timeout_s, recv_timeout_s : float
        How long to wait for the coordinator / for a counted datagram [s].
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s].
    traffic_sink : PacketSink or None
        Also gets every packet this aircraft transmits (a live ground-station
        stream); never read back.
    """

    def __init__(
        self,
        settings: SurveillanceSettings,
        *,
        index: int,
        agent_ids: Sequence[str],
        radius_m: FloatArray,
        frame: LocalFrame,
        physics_hz: int,
        seed: int,
        sock: socket.socket,
        peers: Sequence[tuple[str, int]],
        conn: Connection,
        control_timeout_s: float = 60.0,
        recv_timeout_s: float = 5.0,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
        traffic_sink: PacketSink | None = None,
    ) -> None:
        if settings.intruders:
            raise ValueError("intruders are not supported with transport = 'udp'")
        self.settings = settings
        self.index = index
        self.agent_ids = tuple(agent_ids)
        self.n = len(self.agent_ids)
        self.radius_m = np.asarray(radius_m, dtype=float)
        self.frame = frame
        self.physics_hz = int(physics_hz)
        self.period_ticks = round(physics_hz / settings.rate_hz)
        self.seed = seed
        self.sock = sock
        self.peers = [tuple(p) for p in peers]
        self._peer_of = {p: k for k, p in enumerate(self.peers)}
        self.conn = conn
        self.control_timeout_s = control_timeout_s
        self.recv_timeout_s = recv_timeout_s
        self.epoch_unix_s = epoch_unix_s
        self.traffic_sink = traffic_sink
        self.key = key_from_passphrase(settings.key_passphrase) if settings.signing else None
        others = [k for k in range(self.n) if k != index]
        self._columns = np.array([index, *others])  # own slot first, then j != i ascending
        self._init_state()

    def _init_state(self) -> None:
        n = self.n
        self.channel = ChannelModel(self.settings, n, self.seed)
        ident = Identity.for_aircraft(self.index + 1, self.agent_ids[self.index])
        self.broadcaster = Broadcaster(
            [ident], self.frame, self.settings.message, key=self.key, epoch_unix_s=self.epoch_unix_s
        )
        self.beacon = HeartbeatBeacon([ident], key=self.key, epoch_unix_s=self.epoch_unix_s)
        self.store = ReportStore([k + 1 for k in range(n)], [self.index], 0)
        self.receiver = Receiver(
            self.store,
            self.frame,
            self.key,
            on_event=lambda t_s, _r, kind, detail: self._event(t_s, kind, detail),
            slot_name=lambda _r, j: self.agent_ids[j],
        )
        self.sent_to = np.zeros(n, dtype=np.int64)  # datagrams sent to each peer
        self.dropped_to = np.zeros(n, dtype=np.int64)  # packets lost on the way to each peer
        self._expected: list[collections.deque[tuple[float, int]]] = [
            collections.deque() for _ in range(n)
        ]
        self._inbox: list[collections.deque[bytes]] = [collections.deque() for _ in range(n)]
        self._received = np.zeros(n, dtype=np.int64)  # datagrams matched so far per sender
        self._pending: list[tuple[float, int, int, bytes]] = []  # (arrival, tick, sender, data)
        self.sent = 0  # packets this aircraft broadcast
        self.dropped = 0  # packets counted lost on their way here
        self._events: list[SurveillanceEvent] = []
        self.traffic = TrafficLog(self.epoch_unix_s, self.traffic_sink)
        self._last_tick: int | None = None
        self._active = True
        self._truth: FleetState | None = None

    # --- Surveillance interface ------------------------------------------------------

    def reset(self, truth: FleetState, t_s: float) -> None:
        self._init_state()
        self.update(round(t_s * self.physics_hz), t_s, truth)

    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        if tick == self._last_tick:
            return
        self._last_tick = tick
        self._truth = truth
        self._active = bool(truth.active[0])
        if self._active and heartbeat_due(tick, self.physics_hz):
            self.traffic.record(t_s, self.beacon.encode(t_s, [0]))
        if tick % self.period_ticks == 0:
            self._broadcast(tick, t_s, truth)

    def tracks(self, t_s: float) -> TrackTable:
        tick = round(t_s * self.physics_hz)
        self._sync(tick)
        self._apply_due(t_s)
        s = self.settings
        rows = self.receiver.track_rows(
            t_s,
            np.array([self._active]),
            dead_reckoning=s.dead_reckoning,
            max_age_s=s.max_age_s,
        )
        c = self._columns
        return rows.table(self.radius_m[c][None, :], c)

    def statistics(self) -> list[LinkStatistics]:
        rx = self.receiver
        return [
            LinkStatistics(
                sent=self.sent,
                delivered=int(rx.delivered[0]),
                dropped=self.dropped,
                rejected=int(rx.rejected[0]),
                track_age_sum_s=float(rx.track_age_sum_s[0]),
                track_age_samples=int(rx.track_age_samples[0]),
            )
        ]

    def tlog_bytes(self) -> bytes:
        """Every packet this aircraft transmitted, in .tlog format."""
        return self.traffic.to_bytes()

    def describe(self) -> dict[str, Any]:
        """Settings of this aircraft's radio (the coordinator describes the run)."""
        return {"kind": "mavlink", "transport": "udp", "index": self.index}

    def drain_events(self) -> list[SurveillanceEvent]:
        events, self._events = self._events, []
        return events

    def close(self) -> None:
        self.sock.close()
        if self.traffic_sink is not None:
            self.traffic_sink.close()

    # --- send ------------------------------------------------------------------------

    def _broadcast(self, tick: int, t_s: float, truth: FleetState) -> None:
        i = self.index
        pos_err, vel_err = self.channel.sender_noise()
        on = np.ones(self.n, dtype=bool)
        fate = self.channel.fate(np.zeros((self.n, 3)), on, on)  # same draws in every process
        for j in range(self.n):
            if j != i and fate.code[j, i] == DELIVERED:
                self._expected[j].append((t_s + float(fate.delay_s[j, i]), tick))
        if not self._active:
            return
        d = self.broadcaster.encode(
            t_s,
            [0],
            truth.position_m + pos_err[i],
            truth.velocity_mps + vel_err[i],
            truth.orientation_rad,
            truth.body_rates(),
        )[0]
        self.traffic.record(t_s, d.packets)
        self.sent += len(d.packets)
        if d.saturated:
            self._event(t_s, "field_saturated", "a field of its broadcast hit its range limit")
        data = d.data
        for j in range(self.n):
            if j == i:
                continue
            code = int(fate.code[i, j])
            if code == DELIVERED:
                self.sock.sendto(data, self.peers[j])
                self.sent_to[j] += 1
            elif code in (LOST, BLOCKED):
                self.dropped_to[j] += len(d.packets)

    # --- clock and receive -----------------------------------------------------------

    def _sync(self, tick: int) -> None:
        self.conn.send(("at", tick, self.sent_to.tolist(), self._active))
        if not self.conn.poll(self.control_timeout_s):
            raise FlightModelFailure(
                TRANSPORT_ABORT, 0, f"no word from the coordinator in {self.control_timeout_s} s"
            )
        msg = self.conn.recv()
        if msg[0] == "abort":
            raise FlightModelFailure(TRANSPORT_ABORT, 0, str(msg[1]))
        counts = np.asarray(msg[1], dtype=np.int64)
        self._collect(counts, tick)

    def _read_socket(self, timeout_s: float) -> bool:
        self.sock.settimeout(timeout_s)
        try:
            data, addr = self.sock.recvfrom(MAX_DATAGRAM)
        except (TimeoutError, BlockingIOError):
            return False
        j = self._peer_of.get((addr[0], addr[1]))
        if j is None:  # not from the fleet: handled now, like garbage on the air
            self._pending.append((-math.inf, -1, -1, data))
        else:
            self._inbox[j].append(data)
        return True

    def _collect(self, counts: np.ndarray, tick: int) -> None:
        """Match the datagrams counted by the coordinator with the expected arrivals."""
        for j in range(self.n):
            while self._received[j] < counts[j]:
                if not self._inbox[j] and not self._read_socket(self.recv_timeout_s):
                    missing = int(counts[j] - self._received[j])
                    self._event(
                        tick / self.physics_hz,
                        "udp_missing",
                        f"{missing} datagrams from {self.agent_ids[j]} never arrived",
                    )
                    self.dropped += 2 * missing
                    for _ in range(missing):
                        if self._expected[j]:
                            self._expected[j].popleft()
                    self._received[j] = counts[j]
                    break
                while self._inbox[j] and self._received[j] < counts[j]:
                    data = self._inbox[j].popleft()
                    arrival, sent_tick = (
                        self._expected[j].popleft()
                        if self._expected[j]
                        else (tick / self.physics_hz, tick)
                    )
                    self._pending.append((arrival, sent_tick, j, data))
                    self._received[j] += 1
            # expected arrivals of broadcasts a sender that has left never made
            while (
                self._expected[j]
                and self._expected[j][0][1] <= tick
                and self._received[j] >= counts[j]
            ):
                self._expected[j].popleft()

    def _apply_due(self, t_s: float) -> None:
        due = [p for p in self._pending if p[0] <= t_s + ARRIVAL_EPS_S]
        if not due:
            return
        self._pending = [p for p in self._pending if p[0] > t_s + ARRIVAL_EPS_S]
        due.sort(key=lambda p: (p[0], p[1], p[2]))
        if not self._active:
            return
        for arrival, _, _, data in due:
            t_apply = (
                t_s
                if arrival == -math.inf
                else math.ceil((arrival - ARRIVAL_EPS_S) * self.physics_hz) / self.physics_hz
            )
            self._receive(data, t_apply)

    def _receive(self, data: bytes, t_s: float) -> None:
        decoded = self.receiver.decode_bytes(data)
        if np.isfinite(self.settings.range_m) and self._truth is not None:
            own = self._truth.position_m[0]
            far = [
                r
                for r in decoded.reports
                if r.position_m is not None
                and np.linalg.norm(r.position_m - own) > self.settings.range_m
            ]
            if far:
                self.dropped += len(decoded.reports)
                return
        self.receiver.receive(0, decoded, t_s)

    def _event(self, t_s: float, kind: str, detail: str) -> None:
        self._events.append(SurveillanceEvent(float(t_s), 0, kind, detail))

    def final_report(self) -> dict[str, Any]:
        """What the coordinator merges after the run (picklable)."""
        return {
            "sent_to": self.sent_to.tolist(),
            "dropped_to": self.dropped_to.tolist(),
            "tlog": self.traffic.to_bytes(),
        }
