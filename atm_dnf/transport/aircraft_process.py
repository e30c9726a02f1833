"""One aircraft as its own OS process (UDP transport).

Where it sits: :func:`worker_main` is the target of each process that
:func:`atm_dnf.transport.coordinator.run_udp` starts. The process knows the
scenario's settings, the public registry of the fleet (names, system ids,
protected radii) and its OWN start and goal only: it builds a one-aircraft
scenario, its own flight model and planner, and a
:class:`~atm_dnf.transport.link.WorkerLink` as surveillance, runs the usual
:class:`~atm_dnf.run.simulation.Simulation` loop, and sends its log back over the
control pipe when done.

Control messages to the coordinator: ``("hello", index, port, pid)``, then
``("at", ...)`` at every planner tick (see :mod:`atm_dnf.transport.link`),
then ``("done", payload)`` or ``("crashed", text)``.
"""

from __future__ import annotations

import os
import socket
import traceback
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection

import numpy as np

from atm_dnf.geodesy import LocalFrame
from atm_dnf.scenario.model import Scenario
from atm_dnf.transport.ground_station import MavlinkOut

RCVBUF_BYTES = 1 << 21  # room for every datagram of a planner period


@dataclass(frozen=True)
class WorkerConfig:
    """Everything one aircraft's process is given.

    ``scenario`` holds this aircraft only (its own start and goal);
    ``agent_ids`` and ``radius_m`` are the fleet's public registry;
    ``mavlink_out`` is the ground station it streams its own packets to, if any.
    """

    index: int
    scenario: Scenario
    agent_ids: tuple[str, ...]
    radius_m: tuple[float, ...]
    control_timeout_s: float
    recv_timeout_s: float
    mavlink_out: MavlinkOut | None = None


def own_scenario(scenario: Scenario, index: int) -> Scenario:
    """The scenario as aircraft ``index`` knows it: only its own agent."""
    return replace(scenario, agents=(scenario.agents[index],))


def worker_main(config: WorkerConfig, conn: Connection) -> None:
    """Entry point of an aircraft process (never raises; reports over ``conn``)."""
    try:
        _run(config, conn)
    except Exception:
        try:
            conn.send(("crashed", traceback.format_exc()))
        except OSError:
            pass
    finally:
        conn.close()


def _run(config: WorkerConfig, conn: Connection) -> None:
    from atm_dnf.run.simulation import Simulation
    from atm_dnf.transport.link import WorkerLink

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    sock.bind(("127.0.0.1", 0))
    conn.send(("hello", config.index, sock.getsockname()[1], os.getpid()))
    msg = conn.recv()
    if msg[0] != "peers":
        return
    peers = [("127.0.0.1", int(p)) for p in msg[1]]
    sc = config.scenario
    w = sc.world
    link = WorkerLink(
        sc.surveillance,
        index=config.index,
        agent_ids=config.agent_ids,
        radius_m=np.asarray(config.radius_m, dtype=float),
        frame=LocalFrame(w.origin_lat_deg, w.origin_lon_deg, w.origin_alt_m),
        physics_hz=sc.simulation.physics_hz,
        seed=sc.simulation.seed,
        sock=sock,
        peers=peers,
        conn=conn,
        control_timeout_s=config.control_timeout_s,
        recv_timeout_s=config.recv_timeout_s,
        traffic_sink=None if config.mavlink_out is None else config.mavlink_out.open(),
    )
    result = Simulation(sc, surveillance=link).run()
    conn.send(("done", {"result": result, **link.final_report()}))
