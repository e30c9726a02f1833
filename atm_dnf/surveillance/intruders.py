"""Transmitters of spoofed surveillance traffic (scenario ``[[surveillance.intruders]]``).

Where it sits: :class:`MavlinkSurveillance` asks every :class:`Intruder` at
each physics tick whether it transmits, and delivers its datagrams to every
listening aircraft after ``latency_s`` (no loss, no range limit, no jitter:
a worst-case attacker with a strong transmitter).

An intruder does not know the scenario key. It signs its packets with a key
of its own and a signing clock ten minutes ahead, which is exactly the forged
future-timestamped packet that locks a genuine sender out in an unpatched
pymavlink 2.4.50 (see :mod:`atm_dnf.surveillance.signing`). With signing
off, receivers accept its packets like any other; with signing on they reject
them as ``bad_signature``.

* ``ghost``: a non-existent aircraft with system id ``system_id``, flying
  from ``position_m`` with constant ``velocity_mps`` from ``start_s`` on.
* ``false_position``: the messages of the real aircraft ``target`` (its system
  id, ICAO address and callsign) with its true position offset by
  ``offset_m``; velocity and attitude are the target's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import IntruderSpec
from atm_dnf.state import FleetState, FloatArray
from atm_dnf.surveillance.codec import Broadcaster, Datagram, Identity
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S, key_from_passphrase

INTRUDER_PASSPHRASE = "an intruder does not know the scenario key"
INTRUDER_CLOCK_LEAD_S = 600.0  # [s] how far ahead the intruder's signing clock runs


@dataclass
class Intruder:
    """One spoofing transmitter.

    Parameters
    ----------
    spec : IntruderSpec
        Scenario description.
    identity : Identity
        Identity it transmits under (its own, or the target's).
    target_index : int or None
        Fleet index of the impersonated aircraft (``false_position``).
    period_ticks : int
        Physics ticks between two transmissions.
    broadcaster : Broadcaster
        Its encoder (own key, clock ahead).
    """

    spec: IntruderSpec
    identity: Identity
    target_index: int | None
    period_ticks: int
    broadcaster: Broadcaster

    @staticmethod
    def build(
        spec: IntruderSpec,
        *,
        agent_ids: tuple[str, ...],
        frame: LocalFrame,
        message: str,
        physics_hz: int,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
    ) -> Intruder:
        """An intruder from its scenario spec (``agent_ids`` names the fleet, slot order)."""
        target_index: int | None = None
        if spec.kind == "ghost":
            identity = Identity.for_aircraft(spec.system_id, "GHOST")
        elif spec.kind == "false_position":
            if spec.target not in agent_ids:
                raise ValueError(f"intruder target {spec.target!r} is not an agent")
            target_index = agent_ids.index(spec.target)
            identity = Identity.for_aircraft(target_index + 1, spec.target)
        else:
            raise ValueError(f"intruder kind: expected ghost or false_position, got {spec.kind!r}")
        period = max(1, round(physics_hz / spec.rate_hz))
        broadcaster = Broadcaster(
            [identity],
            frame,
            message,
            key=key_from_passphrase(INTRUDER_PASSPHRASE),
            epoch_unix_s=epoch_unix_s,
            timestamp_offset_s=INTRUDER_CLOCK_LEAD_S,
        )
        return Intruder(spec, identity, target_index, period, broadcaster)

    def due(self, tick: int, t_s: float) -> bool:
        """Whether it transmits at physics tick ``tick`` (time ``t_s`` [s])."""
        return tick % self.period_ticks == 0 and t_s >= self.spec.start_s - 1e-9

    def claimed_state(
        self, t_s: float, truth: FleetState
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position [m], velocity [m/s] and attitude [rad] it claims, each shape (1, 3)."""
        if self.target_index is None:
            v = np.asarray(self.spec.velocity_mps, dtype=float)
            p = np.asarray(self.spec.position_m, dtype=float) + v * (t_s - self.spec.start_s)
            att = np.array([0.0, np.arctan2(-v[2], np.hypot(v[0], v[1])), np.arctan2(v[1], v[0])])
            return p[None, :], v[None, :], att[None, :]
        k = self.target_index
        p = truth.position_m[k] + np.asarray(self.spec.offset_m, dtype=float)
        return p[None, :], truth.velocity_mps[k][None, :], truth.orientation_rad[k][None, :]

    def transmit(self, t_s: float, truth: FleetState) -> Datagram:
        """Its datagram at time ``t_s`` [s]."""
        p, v, att = self.claimed_state(t_s, truth)
        return self.broadcaster.encode(t_s, [0], p, v, att)[0]
