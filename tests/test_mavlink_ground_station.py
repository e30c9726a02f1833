"""Ground stations: HEARTBEATs in the tlog; ``atm-dnf run --mavlink-out`` to a listener."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common

from atm_dnf.paths import scenarios_dir
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import IntruderSpec, Scenario
from atm_dnf.scenario.writer import scenario_to_toml
from atm_dnf.surveillance.heartbeat import AUTOPILOT_TYPE, VEHICLE_TYPE
from atm_dnf.surveillance.traffic_log import split_tlog
from atm_dnf.transport.ground_station import MavlinkOut

N_AGENTS = 4
DURATION_S = 3.0  # heartbeats at t = 0, 1, 2, 3 s
SPEED = 20.0  # the 3 s run streams in 0.15 s of wall time
RESULT_FILES = ("states.csv", "summary.csv", "events.csv", "pairs.csv", "traffic.tlog")
LISTEN_TIMEOUT_S = 120.0


def _scenario(**surveillance: object) -> Scenario:
    """The seed scenario, 200 Hz physics, 100 Hz planner, signed ADS-B at 20 Hz, a ghost."""
    sc = load_scenario(scenarios_dir() / "seed_4agents.toml")
    sim = replace(sc.simulation, physics_hz=200, planner_hz=100, duration_s=DURATION_S)
    ghost = IntruderSpec(kind="ghost", system_id=200, position_m=(0.0, 0.0, 0.0), rate_hz=10.0)
    surv = replace(
        sc.surveillance,
        kind="mavlink",
        rate_hz=20.0,
        signing=True,
        key_passphrase="ground station test key",
        intruders=(ghost,),
    )
    return replace(sc, simulation=sim, surveillance=replace(surv, **surveillance))


def _msg_id(packet: bytes) -> int:
    return packet[7] | packet[8] << 8 | packet[9] << 16


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class _Listener:
    """A pymavlink ``udpin`` connection on loopback, read by a thread until stopped."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.messages: list[tuple[int, str, bytes]] = []  # (system id, type, raw packet)
        self.first = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while True:
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                if self._stop.is_set():  # told to stop, and the socket is drained
                    return
                continue
            if msg.get_type() != "BAD_DATA":
                self.messages.append((msg.get_srcSystem(), msg.get_type(), bytes(msg.get_msgbuf())))
                self.first.set()

    def stop(self) -> None:
        """Stop once everything already in the socket has been read."""
        self._stop.set()
        self._thread.join(timeout=10.0)
        self.conn.close()


def _run_cli(path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "atm_dnf",
            "run",
            str(path),
            "--out",
            str(out),
            "--no-plots",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=LISTEN_TIMEOUT_S,
    )


def test_tlog_has_one_fixed_wing_heartbeat_per_aircraft_and_second(tmp_path: Path):
    from atm_dnf.run.execute import execute_run

    out = execute_run(_scenario(), tmp_path / "run", plots=False).out_dir
    packets = split_tlog((out / "traffic.tlog").read_bytes())
    beats = [(stamp, p) for stamp, p in packets if _msg_id(p) == common.MAVLINK_MSG_ID_HEARTBEAT]
    n_seconds = math.floor(DURATION_S) + 1
    assert len(beats) == N_AGENTS * n_seconds
    mav = common.MAVLink(None)
    for k in range(N_AGENTS):
        stamps = sorted(stamp for stamp, p in beats if p[5] == k + 1)
        assert [s - stamps[0] for s in stamps] == [1_000_000 * t for t in range(n_seconds)]
    for _, p in beats:
        msg = mav.decode(bytearray(p))
        assert (msg.type, msg.autopilot) == (VEHICLE_TYPE, AUTOPILOT_TYPE)
        assert msg.type == common.MAV_TYPE_FIXED_WING
        assert p[2] & common.MAVLINK_IFLAG_SIGNED  # signed like the broadcasts of this run


def test_live_stream_reaches_a_pymavlink_listener_without_changing_results(tmp_path: Path):
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_to_toml(_scenario()), encoding="utf-8")
    plain = _run_cli(path, tmp_path / "plain")
    assert plain.returncode == 0, plain.stderr
    port = _free_udp_port()
    listener = _Listener(port)
    try:
        streamed = _run_cli(
            path,
            tmp_path / "streamed",
            "--mavlink-out",
            f"udp:127.0.0.1:{port}",
            "--speed",
            str(SPEED),
        )
    finally:
        listener.stop()
    assert streamed.returncode == 0, streamed.stderr
    for name in RESULT_FILES:
        assert (tmp_path / "plain" / name).read_bytes() == (
            tmp_path / "streamed" / name
        ).read_bytes(), name
    got = listener.messages
    kinds = {(sysid, kind) for sysid, kind, _ in got}
    for sysid in range(1, N_AGENTS + 1):
        assert {(sysid, "HEARTBEAT"), (sysid, "ATTITUDE"), (sysid, "ADSB_VEHICLE")} <= kinds
    assert (200, "ADSB_VEHICLE") in kinds  # the ghost is streamed too
    # every packet received is a packet of the run's tlog, byte for byte
    recorded = {p for _, p in split_tlog((tmp_path / "plain" / "traffic.tlog").read_bytes())}
    assert all(raw in recorded for _, _, raw in got)
    heartbeats = sum(1 for _, kind, _ in got if kind == "HEARTBEAT")
    assert heartbeats <= N_AGENTS * (math.floor(DURATION_S) + 1)


def test_streaming_is_paced_by_the_speed_factor():
    """A stream at speed 4 sends packets of t = 0 .. 1 s over 0.25 s of wall time."""
    port = _free_udp_port()
    stream = MavlinkOut.parse(f"udp:127.0.0.1:{port}", speed=4.0).open()
    started = time.monotonic()
    for k in range(11):
        stream.send(0.1 * k, [b"\xfd"])
    elapsed = time.monotonic() - started
    stream.close()
    assert 0.25 - 0.01 <= elapsed <= 0.25 + 0.2  # [s] sleep granularity and a busy machine
    assert stream.packets_sent + stream.packets_lost == 11


@pytest.mark.parametrize(
    "address",
    [
        "tcp:127.0.0.1:14550",
        "udp:127.0.0.1",
        "udp:127.0.0.1:0",
        "udp:127.0.0.1:70000",
        "udp::14550",
    ],
)
def test_bad_address_is_one_line_exit_2(tmp_path: Path, address: str):
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_to_toml(_scenario()), encoding="utf-8")
    run = _run_cli(path, tmp_path / "run", "--mavlink-out", address)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--mavlink-out" in lines[0] and "udp:HOST:PORT" in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("speed", ["0", "-1", "nan", "inf", "fast"])
def test_bad_speed_is_one_line_exit_2(tmp_path: Path, speed: str):
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_to_toml(_scenario()), encoding="utf-8")
    run = _run_cli(path, tmp_path / "run", "--mavlink-out", "udp:127.0.0.1:14550", "--speed", speed)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--speed" in lines[0]


def test_speed_without_mavlink_out_is_one_line_exit_2(tmp_path: Path):
    path = tmp_path / "scenario.toml"
    path.write_text(scenario_to_toml(_scenario()), encoding="utf-8")
    run = _run_cli(path, tmp_path / "run", "--speed", "2")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--speed" in lines[0] and "--mavlink-out" in lines[0]
    assert not (tmp_path / "run").exists()


def test_ideal_surveillance_refuses_mavlink_out(tmp_path: Path):
    path = scenarios_dir() / "seed_4agents.toml"  # ideal surveillance
    run = _run_cli(path, tmp_path / "run", "--mavlink-out", "udp:127.0.0.1:14550")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1
    assert str(path) in lines[0] and "surveillance.kind" in lines[0] and "ideal" in lines[0]
    assert not (tmp_path / "run").exists()
