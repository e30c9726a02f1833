"""UDP transport: one OS process per aircraft on loopback, lock-step clock, failures reported."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import summarise_pairs, summary_frame, write_run_folder
from atm_dnf.run.reader import read_run_folder
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario
from atm_dnf.scenario.writer import scenario_to_toml
from atm_dnf.transport.coordinator import run_udp

SAME_AS_MEMORY_M = 1e-6  # [m] UDP vs in-memory: same draws, same order; rounding only


def _seed_udp(duration_s: float = 12.0) -> Scenario:
    """The seed scenario, 200 Hz physics / 100 Hz planner and broadcast, over UDP."""
    sc = load_scenario(scenarios_dir() / "seed_4agents.toml")
    sim = replace(sc.simulation, physics_hz=200, planner_hz=100, duration_s=duration_s)
    surv = replace(sc.surveillance, kind="mavlink", rate_hz=100.0, transport="udp")
    return replace(sc, simulation=sim, surveillance=surv)


@pytest.mark.slow
def test_seed_as_four_processes_resolves_and_matches_memory(tmp_path: Path):
    sc = _seed_udp()
    pids: dict[str, int] = {}
    udp = run_udp(sc, on_sync=lambda tick, p: pids.update(p))
    assert udp.status == "ok", udp.reason
    assert len(set(pids.values())) == 4 and os.getpid() not in pids.values()
    assert not summarise_pairs(sc, udp.t_s, udp.position_m, udp.active)["violated"].any()
    assert summary_frame(udp)["arrived"].all()
    mem = Simulation(replace(sc, surveillance=replace(sc.surveillance, transport="memory"))).run()
    assert np.abs(udp.position_m - mem.position_m).max() <= SAME_AS_MEMORY_M
    assert udp.link_stats == mem.link_stats
    assert udp.tlog is not None and mem.tlog is not None and len(udp.tlog) == len(mem.tlog)
    folder = read_run_folder(write_run_folder(udp, tmp_path / "udp"))
    assert folder.manifest["status"] == "ok"
    assert (folder.summary["msgs_delivered"] == 2 * 1201 * 3).all()
    assert (folder.events["kind"] == "udp_process").sum() == 4
    assert (tmp_path / "udp" / "traffic.tlog").stat().st_size > 0


def test_killed_process_is_reported_not_hung_on(tmp_path: Path):
    sc = _seed_udp(duration_s=12.0)
    kill_tick = 100  # 0.5 s into the run
    killed: dict[str, int] = {}

    def kill_a2(tick: int, pids: dict[str, int]) -> None:
        if tick >= kill_tick and not killed:
            killed["A2"] = pids["A2"]
            os.kill(pids["A2"], signal.SIGKILL)

    started = time.monotonic()
    result = run_udp(sc, control_timeout_s=20.0, on_sync=kill_a2)
    assert time.monotonic() - started < 60.0
    assert result.status == "failed"
    assert "A2" in result.reason and "died" in result.reason and str(killed["A2"]) in result.reason
    assert any(e.kind == "process_died" and e.agent == "A2" for e in result.events)
    # the others handed in what they logged up to the kill
    k = int(np.searchsorted(result.t_s, kill_tick / 200 - 1e-9))
    assert np.isfinite(result.position_m[:k, [0, 2, 3]]).all()
    assert np.isnan(result.position_m[:, 1]).all()
    folder = read_run_folder(write_run_folder(result, tmp_path / "killed"))
    assert folder.manifest["status"] == "failed" and "A2" in folder.manifest["reason"]
    for pid in killed.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_cli_exits_3_when_an_aircraft_process_is_killed(tmp_path: Path):
    """Through the real command line: kill one aircraft process of a running ``atm-dnf run``.

    The run streams its traffic to a listener (``--mavlink-out``) at half real
    time (20 s of flight in 40 s); the kill comes when the listener has received
    an ATTITUDE stamped 1 s or later, so every process is flying in lock-step.
    """
    path = tmp_path / "seed_udp.toml"
    path.write_text(scenario_to_toml(_seed_udp(duration_s=20.0)), encoding="utf-8")
    out = tmp_path / "run"
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    address = f"udp:127.0.0.1:{listener.getsockname()[1]}"
    args = ["run", str(path), "--out", str(out), "--no-plots", "--mavlink-out", address]
    cli = subprocess.Popen([sys.executable, "-m", "atm_dnf", *args, "--speed", "0.5"])
    try:
        try:
            t_flown_s = _wait_for_attitude(listener, at_least_s=1.0, timeout_s=120.0)
        finally:
            listener.close()
        assert t_flown_s >= 1.0, "no ATTITUDE of t >= 1 s reached the listener"
        workers = [
            pid
            for pid in _children(cli.pid)
            if "spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        ]
        assert len(workers) == 4, "the aircraft processes are not all running"
        os.kill(workers[1], signal.SIGKILL)
        killed_at = time.monotonic()
        assert cli.wait(timeout=120) == 3
        assert time.monotonic() - killed_at < 30.0  # reported, not hung on
    finally:
        if cli.poll() is None:
            cli.kill()
            cli.wait()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "died" in manifest["reason"]


def _wait_for_attitude(sock: socket.socket, *, at_least_s: float, timeout_s: float) -> float:
    """Read MAVLink datagrams until an ATTITUDE with time_boot_ms >= ``at_least_s``
    arrives; its time [s] (-1 on timeout)."""
    parser = common.MAVLink(None)
    parser.robust_parsing = True
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data = sock.recv(65_535)
        except TimeoutError:
            break
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() == "ATTITUDE" and msg.time_boot_ms >= 1000 * at_least_s:
                return float(msg.time_boot_ms) / 1000
    return -1.0


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


def test_udp_refuses_intruders_and_in_process_simulation():
    from atm_dnf.errors import InputError
    from atm_dnf.scenario.model import IntruderSpec
    from atm_dnf.surveillance.mavlink_surveillance import MavlinkSurveillance

    sc = _seed_udp()
    bad = replace(
        sc, surveillance=replace(sc.surveillance, intruders=(IntruderSpec(kind="ghost"),))
    )
    with pytest.raises(InputError, match=r"surveillance\.intruders"):
        run_udp(bad)
    with pytest.raises(InputError, match=r"surveillance\.transport"):
        MavlinkSurveillance.from_scenario(sc)
