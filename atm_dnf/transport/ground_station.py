"""A run's MAVLink traffic streamed live to a ground station (``atm-dnf run --mavlink-out``).

Where it sits: ``atm-dnf run SCENARIO --mavlink-out udp:HOST:PORT [--speed F]``
gives the run's MAVLink surveillance a :class:`GroundStationStream` as the
:class:`~atm_dnf.surveillance.traffic_log.PacketSink` of its traffic log: every
packet that goes into ``traffic.tlog`` (each aircraft's broadcasts, its 1 Hz
HEARTBEAT, intruders) is also sent, one UDP datagram per packet, to
``HOST:PORT``, where QGroundControl, MAVProxy (``--master=udpin:HOST:PORT``)
or Mission Planner listen, and lists each aircraft as a vehicle. In the UDP
transport every aircraft process streams its own packets.

Pacing: a packet stamped with simulated time t leaves at wall time
``t0 + t / speed`` (t0 = when the first packet left), so the stream runs at
``speed`` times real time; the simulation waits for the stream, never the
reverse. Nothing comes back: the stream's socket is its own (not the
fleet's), never read, and a ground station that is not listening loses
packets without an error. The run's results are therefore the same with and
without the stream.

With ideal surveillance there is no MAVLink traffic to stream:
``--mavlink-out`` is refused (exit 2) rather than encoding the truth for the
stream only, which would show a ground station traffic that the planners
never saw.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from atm_dnf.errors import InputError, problem
from atm_dnf.scenario.model import Scenario

if TYPE_CHECKING:  # pymavlink is imported only when a run streams
    from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

SCHEME = "udp"


@dataclass(frozen=True)
class MavlinkOut:
    """Where and how fast to stream (``--mavlink-out udp:HOST:PORT --speed F``).

    Attributes
    ----------
    host : str
        Ground station host name or address.
    port : int
        Its UDP port, 1..65535.
    speed : float
        Simulated seconds per wall-clock second (> 0; 1 = real time).
    """

    host: str
    port: int
    speed: float = 1.0

    @staticmethod
    def parse(text: str, speed: float = 1.0) -> MavlinkOut:
        """``udp:HOST:PORT`` (an IPv6 HOST in brackets) and a speed factor.

        Raises
        ------
        ValueError
            One line: what was expected and what was given.
        """
        expected = f"{SCHEME}:HOST:PORT with a resolvable HOST and PORT in 1..65535"
        scheme, _, rest = text.partition(":")
        host, _, port_text = rest.rpartition(":")
        host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
        if scheme != SCHEME or not host or not port_text.isdigit():
            raise ValueError(f"expected {expected}, got {text!r}")
        port = int(port_text)
        if not 1 <= port <= 65535:
            raise ValueError(f"expected {expected}, got {text!r}")
        try:
            socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except (OSError, UnicodeError) as err:
            raise ValueError(f"expected {expected}, got {text!r} ({err})") from None
        if not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed: expected a finite factor > 0, got {speed!r}")
        return MavlinkOut(host, port, float(speed))

    def open(self) -> GroundStationStream:
        """A stream to this address (one socket)."""
        return GroundStationStream(self)


def check_streamable(scenario: Scenario) -> None:
    """Refuse ``--mavlink-out`` for a scenario without MAVLink traffic.

    Raises
    ------
    InputError
        One line naming the scenario file and ``surveillance.kind``.
    """
    kind = scenario.surveillance.kind
    if kind != "mavlink":
        raise InputError(
            [
                problem(
                    scenario.source or "<scenario>",
                    "surveillance.kind",
                    '"mavlink" for --mavlink-out (ideal surveillance sends no MAVLink)',
                    kind,
                )
            ]
        )


class GroundStationStream:
    """Sends recorded packets to a ground station at scaled real time.

    Parameters
    ----------
    target : MavlinkOut
        Address and speed factor.
    """

    def __init__(self, target: MavlinkOut) -> None:
        self.target = target
        family, kind, proto, _, address = socket.getaddrinfo(
            target.host, target.port, type=socket.SOCK_DGRAM
        )[0]
        self._address: Any = address
        self._sock = socket.socket(family, kind, proto)
        self._t0_wall: float | None = None
        self.packets_sent = 0
        self.packets_lost = 0  # the OS refused them (nobody listening, buffer full)

    def send(self, t_s: float, packets: Sequence[bytes]) -> None:
        """Send ``packets`` of simulated time ``t_s`` [s], once their wall time has come."""
        now = time.monotonic()
        if self._t0_wall is None:
            self._t0_wall = now - t_s / self.target.speed
        wait_s = self._t0_wall + t_s / self.target.speed - now
        if wait_s > 0.0:
            time.sleep(wait_s)
        for packet in packets:
            try:
                self._sock.sendto(packet, self._address)
                self.packets_sent += 1
            except OSError:
                self.packets_lost += 1

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()


def live_surveillance(scenario: Scenario, target: MavlinkOut) -> MavlinkSurveillance:
    """The in-memory MAVLink surveillance of ``scenario`` with its traffic streamed to
    ``target`` (for :class:`~atm_dnf.run.simulation.Simulation`; closing it closes
    the stream)."""
    from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

    check_streamable(scenario)
    return MavlinkSurveillance.from_scenario(scenario, traffic_sink=target.open())
