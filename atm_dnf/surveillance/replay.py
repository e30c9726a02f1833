"""Surveillance replayed from a recorded ``traffic.tlog``, through the one receive path.

Where it sits: a :class:`TlogReplay` is a :class:`~atm_dnf.surveillance.tracks.Surveillance`
whose tracks come from the bytes of a ``.tlog`` (a run folder's
``traffic.tlog``, or a ground station's telemetry log) instead of a live
channel: every recorded packet reaches every listening aircraft except its
sender at its recorded time, with no loss and no delay, and goes through the
same :class:`~atm_dnf.surveillance.receiver.Receiver` as live traffic
(decode, signing check, report store, counters, events). A planner can fly
against recorded traffic (open-loop studies of what a fleet would have
known), and the tracks of a lossless, zero-latency run are rebuilt exactly.

Datagrams: a ``.tlog`` keeps packets, not datagrams. Consecutive packets with
the same time stamp and system id form one datagram until a message id
repeats (an aircraft's ATTITUDE + position message, as it sent them).
Packets that are not position or attitude messages (HEARTBEAT) are decoded
and ignored, as a receiver ignores them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import Scenario, SurveillanceSettings
from atm_dnf.state import FleetState, FloatArray
from atm_dnf.surveillance.codec import Datagram
from atm_dnf.surveillance.receiver import Receiver
from atm_dnf.surveillance.report_store import ReportStore
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S, key_from_passphrase
from atm_dnf.surveillance.tracks import LinkStatistics, Surveillance, SurveillanceEvent, TrackTable
from atm_dnf.surveillance.traffic_log import US_PER_S, split_tlog

HEARTBEAT_ID = 0  # MAVLink message id of HEARTBEAT (not counted as sent, as live)
ARRIVAL_EPS_S = 0.5e-6  # [s] half the stamps' 1 us: a packet stamped t arrives at the tick of t


@dataclass(frozen=True)
class RecordedDatagram:
    """One datagram rebuilt from a tlog.

    Attributes
    ----------
    t_s : float
        Simulated time it was sent [s].
    end_byte : int
        Offset in the tlog just after its last packet.
    datagram : Datagram
    """

    t_s: float
    end_byte: int
    datagram: Datagram


def recorded_datagrams(tlog: bytes, epoch_unix_s: float) -> list[RecordedDatagram]:
    """The datagrams of a ``.tlog``, in file order (see the module docstring)."""
    out: list[RecordedDatagram] = []
    group: list[bytes] = []
    key: tuple[int, int] | None = None
    msg_ids: set[int] = set()
    pos = 0

    epoch_us = round(epoch_unix_s * US_PER_S)  # integer arithmetic: a UNIX time in
    # microseconds as a float has only ~0.2 us resolution

    def close() -> None:
        if group and key is not None:
            t_s = (key[0] - epoch_us) / US_PER_S
            out.append(RecordedDatagram(t_s, pos, Datagram(key[1], tuple(group), False)))

    for stamp, packet in split_tlog(tlog):
        sysid, msg_id = _header(packet)
        if key != (stamp, sysid) or msg_id in msg_ids:
            close()
            group, key, msg_ids = [], (stamp, sysid), set()
        group.append(packet)
        msg_ids.add(msg_id)
        pos += 8 + len(packet)
    close()
    return out


def _header(packet: bytes) -> tuple[int, int]:
    """(system id, message id) of a MAVLink v1 or v2 packet (-1 if too short)."""
    if len(packet) >= 10 and packet[0] == 0xFD:
        return packet[5], packet[7] | packet[8] << 8 | packet[9] << 16
    if len(packet) >= 6:
        return packet[3], packet[5]
    return -1, -1


class TlogReplay(Surveillance):
    """Tracks of N aircraft rebuilt from recorded MAVLink traffic.

    Parameters
    ----------
    tlog : bytes
        The recording (``.tlog`` format).
    settings : SurveillanceSettings
        Signing key, track age limit and dead reckoning of the receivers.
    agent_ids : sequence of str, length N
        The fleet (index k has system id k + 1).
    radius_m : ndarray, shape (N,)
        Protected radii [m].
    frame : LocalFrame
        Scenario NED frame.
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s] of the recording.
    """

    def __init__(
        self,
        tlog: bytes,
        settings: SurveillanceSettings,
        *,
        agent_ids: Sequence[str],
        radius_m: FloatArray,
        frame: LocalFrame,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
    ) -> None:
        self.tlog = bytes(tlog)
        self.settings = settings
        self.agent_ids = tuple(agent_ids)
        self.n_agents = len(self.agent_ids)
        self.radius_m = np.asarray(radius_m, dtype=float)
        self.frame = frame
        self.epoch_unix_s = float(epoch_unix_s)
        self.key = key_from_passphrase(settings.key_passphrase) if settings.signing else None
        self.recording = recorded_datagrams(self.tlog, self.epoch_unix_s)
        fleet = range(1, self.n_agents + 1)
        foreign = {d.datagram.system_id for d in self.recording} - set(fleet) - {-1}
        self.n_foreign = len(foreign)
        n = self.n_agents
        self._radius_table = np.broadcast_to(
            np.concatenate([self.radius_m, np.full(self.n_foreign, float(np.max(self.radius_m)))])[
                None, :
            ],
            (n, n + self.n_foreign),
        ).copy()
        self._init_state()

    @classmethod
    def from_scenario(cls, scenario: Scenario, tlog: bytes, **kwargs: Any) -> TlogReplay:
        """Replay ``tlog`` to the fleet of ``scenario`` with its surveillance settings."""
        w = scenario.world
        return cls(
            tlog,
            scenario.surveillance,
            agent_ids=[a.id for a in scenario.agents],
            radius_m=np.array([a.radius_m for a in scenario.agents], dtype=float),
            frame=LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m),
            **kwargs,
        )

    def _init_state(self) -> None:
        n = self.n_agents
        self.store = ReportStore(range(1, n + 1), range(n), self.n_foreign)
        self.receiver = Receiver(
            self.store, self.frame, self.key, on_event=self._event, slot_name=self._slot_name
        )
        self._next = 0  # first recorded datagram not yet delivered
        self._sent = np.zeros(n, dtype=np.int64)
        self._sent_by_others = 0  # packets of system ids outside the fleet
        self._listening = np.ones(n, dtype=bool)
        self._events: list[SurveillanceEvent] = []

    def reset(self, truth: FleetState, t_s: float) -> None:
        """Forget everything and deliver what was recorded up to ``t_s`` [s]."""
        if truth.n_agents != self.n_agents:
            raise ValueError(f"truth: expected {self.n_agents} aircraft, got {truth.n_agents}")
        self._init_state()
        self.update(0, t_s, truth)

    def update(self, tick: int, t_s: float, truth: FleetState) -> None:
        """Deliver every recorded datagram sent by ``t_s`` [s] to the aircraft still flying."""
        self._listening = truth.active.copy()
        rec = self.recording
        while self._next < len(rec) and rec[self._next].t_s <= t_s + ARRIVAL_EPS_S:
            item = rec[self._next]
            self._next += 1
            sender = item.datagram.system_id - 1
            n_packets = sum(1 for p in item.datagram.packets if _header(p)[1] != HEARTBEAT_ID)
            if 0 <= sender < self.n_agents:
                self._sent[sender] += n_packets
            else:
                self._sent_by_others += n_packets
            decoded = self.receiver.decode_bytes(item.datagram.data)
            for r in np.flatnonzero(self._listening).tolist():
                if r != sender:
                    self.receiver.receive(r, decoded, item.t_s)

    def tracks(self, t_s: float) -> TrackTable:
        """Track table at ``t_s`` [s], shape (N, N + G)."""
        s = self.settings
        rows = self.receiver.track_rows(
            t_s, self._listening, dead_reckoning=s.dead_reckoning, max_age_s=s.max_age_s
        )
        return rows.table(self._radius_table.copy())

    def statistics(self) -> list[LinkStatistics]:
        """Per aircraft: state packets it had sent in the recording so far (HEARTBEATs
        are not counted, as in a live run); reports accepted and packets refused at
        it; mean age of its valid tracks."""
        rx = self.receiver
        return [
            LinkStatistics(
                sent=int(self._sent[i]),
                delivered=int(rx.delivered[i]),
                dropped=0,
                rejected=int(rx.rejected[i]),
                track_age_sum_s=float(rx.track_age_sum_s[i]),
                track_age_samples=int(rx.track_age_samples[i]),
            )
            for i in range(self.n_agents)
        ]

    def drain_events(self) -> list[SurveillanceEvent]:
        """Rejections and expired tracks since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def tlog_bytes(self) -> bytes:
        """The part of the recording replayed so far."""
        end = self.recording[self._next - 1].end_byte if self._next else 0
        return self.tlog[:end]

    def describe(self) -> dict[str, Any]:
        """What was replayed, for the run manifest (``packets_sent_by_intruders``:
        packets of system ids outside the fleet; a forger using a fleet id is
        counted as that aircraft)."""
        return {
            "kind": "replay",
            "signing": self.settings.signing,
            "datagrams_recorded": len(self.recording),
            "datagrams_replayed": self._next,
            "unregistered_senders": self.n_foreign,
            "packets_sent_by_intruders": self._sent_by_others,
            "tlog_bytes": len(self.tlog_bytes()),
        }

    def _slot_name(self, receiver: int, slot: int) -> str:
        if slot < self.n_agents:
            return self.agent_ids[slot]
        sysid = int(self.store.foreign_ids[receiver, slot - self.n_agents])
        return f"unregistered system id {sysid}"

    def _event(self, t_s: float, agent: int, kind: str, detail: str) -> None:
        self._events.append(SurveillanceEvent(float(t_s), agent, kind, detail))
