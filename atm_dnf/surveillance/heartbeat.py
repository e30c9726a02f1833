"""HEARTBEATs for ground stations: each aircraft announces itself once a second.

Where it sits: every MAVLink surveillance (in memory and each UDP aircraft
process) records one HEARTBEAT per active aircraft at every whole second of
simulated time (t = 0, 1, 2, ... s) in its ``traffic.tlog`` and in the live
stream (``atm-dnf run --mavlink-out``), so that QGroundControl, MAVProxy or
Mission Planner list every aircraft as a vehicle when they replay the log or
watch the stream. HEARTBEATs go to no receiver of the fleet (a receiver would
ignore them anyway: they carry no state), so the planner's tracks, the message
statistics and every result file but ``traffic.tlog`` are the same with them.

Fields: ``type = MAV_TYPE_FIXED_WING``, ``autopilot = MAV_AUTOPILOT_GENERIC``
(a generic autopilot with the full common message set: ground stations drop
vehicles whose heartbeat says ``MAV_AUTOPILOT_INVALID``, which means "not a
flight controller"), ``base_mode`` = armed, guided and auto (the aircraft
flies itself to its goal), ``custom_mode = 0``, ``system_status =
MAV_STATE_ACTIVE``.

Each aircraft's HEARTBEATs have their own pymavlink encoder (same system and
component id as its broadcasts, own sequence numbers) so that the broadcasts'
bytes, sequence numbers included, do not depend on them. If the scenario
signs, HEARTBEATs are signed with its key on link id 1 (their own signing
stream, so their timestamps never look like replays of the broadcasts').
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common

from atm_dnf.surveillance.codec import COMPONENT_ID, Identity
from atm_dnf.surveillance.packet_arrays import PacketArrays
from atm_dnf.surveillance.signing import DEFAULT_EPOCH_UNIX_S, SecureMAVLink, signing_timestamp

HEARTBEAT_HZ = 1  # [Hz] as MAVLink recommends
HEARTBEAT_LINK_ID = 1  # signing link id of the heartbeat stream (broadcasts use 0)
VEHICLE_TYPE = common.MAV_TYPE_FIXED_WING
AUTOPILOT_TYPE = common.MAV_AUTOPILOT_GENERIC
BASE_MODE = (
    common.MAV_MODE_FLAG_SAFETY_ARMED
    | common.MAV_MODE_FLAG_GUIDED_ENABLED
    | common.MAV_MODE_FLAG_AUTO_ENABLED
)
SYSTEM_STATUS = common.MAV_STATE_ACTIVE


def heartbeat_due(tick: int, physics_hz: int) -> bool:
    """Whether physics tick ``tick`` is a whole second (t = 0, 1, 2, ... s)."""
    return tick % (physics_hz // HEARTBEAT_HZ) == 0


class HeartbeatBeacon:
    """Encodes the HEARTBEATs of a group of aircraft.

    Parameters
    ----------
    identities : sequence of Identity
        One per aircraft (system ids).
    key : bytes or None
        Signing key of the scenario (None: unsigned).
    epoch_unix_s : float
        UNIX time of simulated t = 0 [s] (signing timestamps).
    """

    def __init__(
        self,
        identities: Sequence[Identity],
        *,
        key: bytes | None = None,
        epoch_unix_s: float = DEFAULT_EPOCH_UNIX_S,
    ) -> None:
        self.epoch_unix_s = epoch_unix_s
        # every HEARTBEAT says the same: one message, packed by each aircraft's encoder
        self._message = common.MAVLink_heartbeat_message(
            VEHICLE_TYPE, AUTOPILOT_TYPE, BASE_MODE, 0, SYSTEM_STATUS, 3
        )
        self._identities = tuple(identities)
        # unsigned HEARTBEATs are packed as arrays (pymavlink's bytes); False: one pack each
        self.packs_as_arrays = key is None
        self._arrays = PacketArrays(common.MAVLink_heartbeat_message)
        self._columns = {n: getattr(self._message, n) for n in self._arrays.dtype.names or ()}
        # the same payload for everyone, filled once (None: struct would refuse it)
        self._payloads = self._arrays.payloads(self._columns, len(self._identities))
        self._links = [
            SecureMAVLink(
                ident.system_id,
                COMPONENT_ID,
                key=key,
                sign_outgoing=key is not None,
                link_id=HEARTBEAT_LINK_ID,
            )
            for ident in identities
        ]

    def encode(self, t_s: float, index: Sequence[int]) -> list[bytes]:
        """One HEARTBEAT packet per aircraft in ``index`` (rows of ``identities``),
        sent at simulated time ``t_s`` [s]."""
        if self.packs_as_arrays and len(index):
            links = [self._links[k] for k in index]
            seq = [link.seq for link in links]
            sysid = [self._identities[k].system_id for k in index]
            payloads = self._payloads
            packets = (
                None
                if payloads is None
                else self._arrays.frame(payloads[: len(index)], seq, sysid, COMPONENT_ID)
            )
            if packets is not None:
                for link, s in zip(links, seq, strict=True):
                    link.seq = (s + 1) % 256
                return packets
        ts = signing_timestamp(t_s, self.epoch_unix_s)
        out: list[bytes] = []
        for k in index:
            link = self._links[k]
            if link.signing.sign_outgoing:
                link.signing.timestamp = max(link.signing.timestamp, ts)
            out.append(link.pack(self._message))
        return out
