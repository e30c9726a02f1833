"""MAVLink surveillance benchmark: run time against ideal, codec throughput (README figures).

1. **Run time, MAVLink against ideal**, 16 aircraft, ADSB_VEHICLE + ATTITUDE
   broadcast at 2 Hz, no loss, in-memory transport (target: at most 1.2x):

   - ``ring16-kinematic``: 16 c172p-sized aircraft on a 4 km ring swapping
     sides, kinematic model, flyable policy, physics 120 Hz, planner 10 Hz
     (the cheapest dynamics, so the largest relative overhead);
   - ``ring16-jsbsim``: the same ring flown by JSBSim c172p (``--jsbsim``);
   - ``sphere16-paper``: the paper world, 16 agents swapping through a sphere,
     physics and planner 1 kHz.

   One untimed run of each first (the compiled planner's cache loads there);
   then ideal and MAVLink alternate; each figure is the median of the repeats
   (other processes on the machine move absolute timings by tens of percent;
   the load average at the start and the end is printed and in the JSON).
2. **Codec throughput** [messages/s], unsigned and signed: encode (state ->
   ATTITUDE + ADSB_VEHICLE bytes, 16 aircraft per call; unsigned packets are packed
   as arrays, signed ones by pymavlink), decode (packets ->
   verified messages -> NED reports; also through pymavlink's byte-stream
   parser, the path of raw datagrams, and the fleet path that decodes one
   broadcast instant into arrays), and a whole broadcast instant (encode,
   decode once, store at 15 receivers each).
3. **Live stream overhead** (``atm-dnf run --mavlink-out``): the MAVLink
   ring run with its traffic streamed to a UDP port on loopback at an
   unbounded speed factor (no pacing sleeps), against the same run without
   the stream, alternating.

Run: ``.venv/bin/python benchmarks/bench_mavlink.py [--quick] [--jsbsim] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from atm_dnf.geodesy import LocalFrame
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.surveillance.codec import Broadcaster, Identity, interpret
from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance
from atm_dnf.surveillance.receiver import Receiver
from atm_dnf.surveillance.report_store import ReportStore
from atm_dnf.surveillance.signing import SecureMAVLink, key_from_passphrase
from atm_dnf.transport.ground_station import MavlinkOut, live_surveillance
from benchmarks.scenes import sphere_swap

N = 16
BROADCAST_HZ = 2.0


def ring16(model: str, duration_s: float) -> Scenario:
    """16 c172p-sized aircraft on a 4 km ring, each flying to the opposite side."""
    agents = []
    for i in range(N):
        a = 2.0 * math.pi * i / N
        z = 30.0 * ((i % 3) - 1)
        start = (-4000.0 * math.cos(a), -4000.0 * math.sin(a), z)
        goal = (4000.0 * math.cos(a), 4000.0 * math.sin(a), z)
        agents.append(
            AgentSpec(f"A{i + 1}", 150.0, start, (0.0, 0.0, a), goal, (0.0, a), "c172p", 50.0)
        )
    sim = SimulationSettings(
        model=model,
        speed_policy="flyable",
        duration_s=duration_s,
        physics_hz=120,
        planner_hz=10,
        log_hz=10,
        autopilot_hz=30,
    )
    return Scenario(
        f"ring16_{model}",
        World(6000.0, 37.62, -122.38, 1500.0),
        sim,
        PlannerParams(k=4.0),
        SurveillanceSettings(),
        tuple(agents),
    )


def with_mavlink(sc: Scenario) -> Scenario:
    return replace(sc, surveillance=SurveillanceSettings(kind="mavlink", rate_hz=BROADCAST_HZ))


UNPACED = 1e12  # speed factor of the streamed runs: never waits for the wall clock


def timed_run(sc: Scenario, stream_to: MavlinkOut | None = None) -> tuple[float, float]:
    """(wall, CPU) time of one run [s], optionally streaming its traffic."""
    wall, cpu = time.perf_counter(), time.process_time()
    live = None if stream_to is None else live_surveillance(sc, stream_to)
    result = Simulation(sc, surveillance=live).run()
    if result.status != "ok":
        raise RuntimeError(f"{sc.name}: {result.reason}")
    return time.perf_counter() - wall, time.process_time() - cpu


def compare(sc: Scenario, repeats: int) -> dict[str, float]:
    """Median wall and CPU times of ideal and MAVLink runs, alternating."""
    ideal, mav = [], []
    m = with_mavlink(sc)
    timed_run(sc)  # warm-up: the compiled planner's cache and the imports load here
    timed_run(m)
    for _ in range(repeats):
        ideal.append(timed_run(sc))
        mav.append(timed_run(m))
    return {
        "ideal_wall": statistics.median(x[0] for x in ideal),
        "mav_wall": statistics.median(x[0] for x in mav),
        "ideal_cpu": statistics.median(x[1] for x in ideal),
        "mav_cpu": statistics.median(x[1] for x in mav),
    }


def stream_overhead(sc: Scenario, repeats: int) -> dict[str, float]:
    """Median CPU times of the MAVLink run with and without the live stream, alternating."""
    m = with_mavlink(sc)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # bound, never read: the OS
    sink.bind(("127.0.0.1", 0))  # drops what overflows, as with a slow ground station
    target = MavlinkOut("127.0.0.1", sink.getsockname()[1], UNPACED)
    plain, streamed = [], []
    for _ in range(repeats):
        plain.append(timed_run(m))
        streamed.append(timed_run(m, target))
    sink.close()
    return {
        "plain_cpu": statistics.median(x[1] for x in plain),
        "streamed_cpu": statistics.median(x[1] for x in streamed),
    }


def codec_throughput(repeats: int, signing: bool) -> dict[str, float]:
    """Messages per second of encode, decode and fan-out delivery (16 aircraft)."""
    frame = LocalFrame(37.62, -122.38, 1500.0)
    key = key_from_passphrase("bench") if signing else None
    ids = [Identity.for_aircraft(k + 1, f"A{k + 1}") for k in range(N)]
    rng = np.random.default_rng(0)
    pos = rng.normal(0, 1, (N, 3)) * np.array([3000.0, 3000.0, 100.0])  # [m] a 6 km airspace
    vel = rng.normal(0, 1, (N, 3)) * np.array([50.0, 50.0, 3.0])  # [m/s]
    att = rng.normal(0, 0.5, (N, 3))
    b = Broadcaster(ids, frame, key=key)
    start = time.perf_counter()
    for r in range(repeats):
        datagrams = b.encode(float(r), range(N), pos, vel, att)
    enc = 2 * N * repeats / (time.perf_counter() - start)
    rx = SecureMAVLink(key=key)
    start = time.perf_counter()
    for _ in range(repeats):
        parsed = [rx.decode_packets(d.packets)[0] for d in datagrams]
        interpret(parsed, frame)
    dec = 2 * N * repeats / (time.perf_counter() - start)
    store = ReportStore(range(1, N + 1), range(N))
    receiver = Receiver(store, frame, key, on_event=lambda *_: None, slot_name=lambda *_: "")
    start = time.perf_counter()
    for _ in range(repeats):
        receiver.decode_fleet(datagrams)  # arrays when unsigned, the general path when signed
    dec_fleet = 2 * N * repeats / (time.perf_counter() - start)
    start = time.perf_counter()
    for _ in range(repeats):
        parsed = [rx.parse_datagram(d.data)[0] for d in datagrams]
        interpret(parsed, frame)
    dec_stream = 2 * N * repeats / (time.perf_counter() - start)
    settings = SurveillanceSettings(
        kind="mavlink", rate_hz=BROADCAST_HZ, signing=signing, key_passphrase="bench"
    )
    sv = MavlinkSurveillance(
        settings,
        agent_ids=[f"A{k + 1}" for k in range(N)],
        radius_m=np.full(N, 150.0),
        frame=frame,
        physics_hz=120,
    )
    from atm_dnf.state import FleetState

    truth = FleetState(pos, att, np.full(N, 50.0))
    sv.reset(truth, 0.0)
    start = time.perf_counter()
    for r in range(1, repeats + 1):
        sv.update(60 * r, r * 0.5, truth)  # one broadcast instant: encode, decode once, fan out
    full = 2 * N * repeats / (time.perf_counter() - start)
    delivered = 2 * N * (N - 1) * repeats / (time.perf_counter() - start)
    return {
        "encode": enc,
        "decode": dec,
        "decode_stream": dec_stream,
        "decode_fleet_broadcast": dec_fleet,
        "broadcast_instant": full,
        "deliveries": delivered,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    parser.add_argument("--jsbsim", action="store_true", help="also the JSBSim ring (slow)")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the figures here")
    args = parser.parse_args(argv)
    figures: dict[str, dict[str, float]] = {}
    figures["load_average_start"] = dict(
        zip(("1min", "5min", "15min"), os.getloadavg(), strict=True)
    )
    repeats = args.repeats or (1 if args.quick else 3)
    cases = [
        ("ring16-kinematic", ring16("kinematic", 30.0 if args.quick else 120.0)),
        ("sphere16-paper", sphere_swap(N, duration_s=0.3 if args.quick else 1.0)),
    ]
    if args.jsbsim:
        cases.insert(1, ("ring16-jsbsim", ring16("jsbsim", 20.0 if args.quick else 60.0)))
    print(f"run time, {N} aircraft, MAVLink at {BROADCAST_HZ} Hz vs ideal (median of {repeats}):")
    print("  (CPU time of this process is the steadier figure on a shared machine)")
    for name, sc in cases:
        c = compare(sc, repeats)
        figures[f"run_{name}"] = c
        print(
            f"  {name:18s} simulated {sc.simulation.duration_s:6.1f} s: "
            f"wall ideal {c['ideal_wall']:7.2f} s, MAVLink {c['mav_wall']:7.2f} s, "
            f"ratio {c['mav_wall'] / c['ideal_wall']:5.2f} | "
            f"CPU ideal {c['ideal_cpu']:7.2f} s, MAVLink {c['mav_cpu']:7.2f} s, "
            f"ratio {c['mav_cpu'] / c['ideal_cpu']:5.2f}"
        )
    n_codec = 200 if args.quick else 1000
    for signing in (False, True):
        t = codec_throughput(n_codec, signing)
        label = "signed  " if signing else "unsigned"
        figures[f"codec_{label.strip()}"] = t
        print(
            f"codec {label}: encode {t['encode']:8.0f} msg/s, decode {t['decode']:8.0f} msg/s "
            f"(byte-stream parser {t['decode_stream']:8.0f}, fleet broadcast "
            f"{t['decode_fleet_broadcast']:8.0f}), "
            f"broadcast instant {t['broadcast_instant']:8.0f} msg/s "
            f"= {t['deliveries']:8.0f} deliveries/s"
        )
    ring = cases[0][1]
    o = stream_overhead(ring, repeats)
    figures["live_stream_ring16-kinematic"] = o
    print(
        f"live stream (--mavlink-out, unpaced) on ring16-kinematic: CPU without "
        f"{o['plain_cpu']:7.2f} s, with {o['streamed_cpu']:7.2f} s, "
        f"ratio {o['streamed_cpu'] / o['plain_cpu']:5.2f}"
    )
    figures["load_average_end"] = dict(zip(("1min", "5min", "15min"), os.getloadavg(), strict=True))
    print(
        f"load average (1, 5, 15 min): start {tuple(figures['load_average_start'].values())}, "
        f"end {tuple(figures['load_average_end'].values())}"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
