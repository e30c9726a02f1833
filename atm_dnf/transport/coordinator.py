"""The UDP transport: one OS process per aircraft, clocked in lock-step.

Where it sits: :func:`atm_dnf.run.execute.execute_run` calls :func:`run_udp` when
a scenario has ``surveillance.kind = "mavlink"`` and ``transport = "udp"``;
the result is an ordinary :class:`~atm_dnf.run.simulation.RunResult`, written to
the usual run folder (states, summary with message statistics, events,
``traffic.tlog`` of every packet sent).

Processes: ``multiprocessing`` with the ``spawn`` start method (a fresh
interpreter each, no inherited state). Each aircraft process
(:mod:`atm_dnf.transport.aircraft_process`) binds a UDP socket on 127.0.0.1, runs its
own planner and flight model and knows only its own start and goal; aircraft
exchange nothing but MAVLink datagrams.

Clock (lock-step, deterministic): the coordinator holds one control pipe per
process. At every planner tick each process reports ``("at", tick, sent_to,
active)``; when all live processes have reached the same tick, the
coordinator sends each one ``("go", counts)``, the number of datagrams every
other process has sent to it so far, and the process reads exactly those from
its socket before it plans. Physics between planner ticks runs freely in each
process. Because the channel's random draws are shared (same seed), the UDP
run reproduces the in-memory run up to floating-point rounding.

Failures are reported, never hung on: a process that exits without its
final report, crashes, or stays silent for ``control_timeout_s`` ends the run
with status ``failed`` and a reason naming the aircraft (exit code 3); the
other processes are told to abort, hand in what they logged, and are
terminated if they do not.
"""

from __future__ import annotations

import multiprocessing as mp
import struct
import time
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np

from atm_dnf.errors import InputError, problem
from atm_dnf.run.simulation import RunEvent, RunResult
from atm_dnf.scenario.model import Scenario
from atm_dnf.surveillance.tracks import LinkStatistics
from atm_dnf.surveillance.traffic_log import split_tlog
from atm_dnf.transport.aircraft_process import WorkerConfig, own_scenario, worker_main
from atm_dnf.transport.ground_station import MavlinkOut

SyncHook = Callable[[int, dict[str, int]], None]


def run_udp(
    scenario: Scenario,
    *,
    control_timeout_s: float = 60.0,
    start_timeout_s: float = 120.0,
    recv_timeout_s: float = 5.0,
    on_sync: SyncHook | None = None,
    mavlink_out: MavlinkOut | None = None,
) -> RunResult:
    """Fly ``scenario`` with one process per aircraft exchanging MAVLink over UDP.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario with MAVLink surveillance (no intruders).
    control_timeout_s : float
        Longest wait for any process at a clock step [s].
    start_timeout_s : float
        Longest wait for the processes to start [s].
    recv_timeout_s : float
        Longest wait of a process for a counted datagram [s].
    on_sync : callable(tick, pids) or None
        Called at every clock step with the tick and ``{agent id: pid}``
        (monitoring; the tests use it to kill a process mid-run).
    mavlink_out : MavlinkOut or None
        Ground station every aircraft process streams its packets to
        (:mod:`atm_dnf.transport.ground_station`).
    """
    src = scenario.source or "<scenario>"
    surv = scenario.surveillance
    problems = []
    if surv.kind != "mavlink":
        problems.append(
            problem(src, "surveillance.kind", '"mavlink" with transport = "udp"', surv.kind)
        )
    if surv.intruders:
        problems.append(
            problem(
                src,
                "surveillance.intruders",
                'none with transport = "udp" (use "memory")',
                len(surv.intruders),
            )
        )
    if problems:
        raise InputError(problems)
    started = time.perf_counter()
    if mavlink_out is not None:  # a paced process waits a planner period of wall time per step
        control_timeout_s += 1.0 / scenario.simulation.planner_hz / mavlink_out.speed
    n = scenario.n_agents
    ids = [a.id for a in scenario.agents]
    radii = tuple(float(a.radius_m) for a in scenario.agents)
    ctx = mp.get_context("spawn")
    procs: list[Any] = []
    conns: list[Connection] = []
    for i in range(n):
        parent, child = ctx.Pipe(duplex=True)
        cfg = WorkerConfig(
            i,
            own_scenario(scenario, i),
            tuple(ids),
            radii,
            control_timeout_s,
            recv_timeout_s,
            mavlink_out,
        )
        p = ctx.Process(
            target=worker_main, args=(cfg, child), name=f"atm-dnf-{ids[i]}", daemon=True
        )
        p.start()
        child.close()
        procs.append(p)
        conns.append(parent)
    clock = _Clock(scenario, ids, procs, conns, control_timeout_s, on_sync)
    try:
        clock.start(start_timeout_s)
        if clock.failure is None:
            clock.run()
    finally:
        clock.shutdown()
    return _merge(scenario, clock, time.perf_counter() - started)


class _Clock:
    """Lock-step state of one UDP run (coordinator side)."""

    def __init__(
        self,
        scenario: Scenario,
        ids: list[str],
        procs: list[Any],
        conns: list[Connection],
        timeout_s: float,
        on_sync: SyncHook | None,
    ) -> None:
        self.scenario = scenario
        self.ids = ids
        self.n = len(ids)
        self.procs = procs
        self.conns = conns
        self.timeout_s = timeout_s
        self.on_sync = on_sync
        self.pids: dict[str, int] = {}
        self.sent_to = np.zeros((self.n, self.n), dtype=np.int64)  # [sender, receiver]
        self.payloads: dict[int, dict[str, Any]] = {}
        self.live: set[int] = set(range(self.n))
        self.waiting: dict[int, int] = {}
        self.started: set[int] = set()  # processes that were given the peer table
        self.failure: str | None = None
        self.events: list[RunEvent] = []
        self.last_tick = 0

    def _t(self) -> float:
        return self.last_tick / self.scenario.simulation.physics_hz

    def _fail(self, reason: str, agent: str = "", kind: str = "transport_failure") -> None:
        if self.failure is None:
            self.failure = reason
        self.events.append(RunEvent(self._t(), agent, kind, reason))

    def start(self, timeout_s: float) -> None:
        ports = [0] * self.n
        deadline = time.monotonic() + timeout_s
        pending = set(range(self.n))
        while pending and self.failure is None:
            ready = wait(
                [self.conns[i] for i in pending] + [self.procs[i].sentinel for i in pending],
                timeout=max(0.0, deadline - time.monotonic()),
            )
            if not ready:
                late = sorted(self.ids[i] for i in pending)
                self._fail(f"processes {late} did not start within {timeout_s} s")
                return
            for i in list(pending):
                if self.conns[i] in ready or self.procs[i].sentinel in ready:
                    msg = self._recv(i)
                    if msg is None:
                        continue
                    if msg[0] != "hello":
                        self._fail(
                            f"process of {self.ids[i]} did not start: {str(msg[1])[-500:]}",
                            self.ids[i],
                        )
                        continue
                    ports[i] = int(msg[2])
                    self.pids[self.ids[i]] = int(msg[3])
                    self.events.append(
                        RunEvent(
                            0.0,
                            self.ids[i],
                            "udp_process",
                            f"pid {msg[3]}, UDP port {msg[2]} on 127.0.0.1",
                        )
                    )
                    pending.discard(i)
        if self.failure is None:
            for c in self.conns:
                c.send(("peers", ports))
            self.started = set(range(self.n))

    def _recv(self, i: int) -> tuple[Any, ...] | None:
        """Next message of process i, or None (and a failure) if it died."""
        conn = self.conns[i]
        try:
            if conn.poll():
                msg: tuple[Any, ...] = conn.recv()
                return msg
        except (EOFError, OSError):
            pass
        p = self.procs[i]
        p.join(timeout=1.0)
        if i in self.live:
            self.live.discard(i)
            self.waiting.pop(i, None)
            self._fail(
                f"process of {self.ids[i]} (pid {p.pid}) died with exit code {p.exitcode} "
                f"at t = {self._t():.3f} s",
                self.ids[i],
                "process_died",
            )
        return None

    def _handle(self, i: int, msg: tuple[Any, ...]) -> None:
        kind = msg[0]
        if kind == "at":
            self.waiting[i] = int(msg[1])
            self.sent_to[i] = np.asarray(msg[2], dtype=np.int64)
        elif kind == "done":
            payload = msg[1]
            self.payloads[i] = payload
            self.sent_to[i] = np.asarray(payload["sent_to"], dtype=np.int64)
            self.live.discard(i)
            self.waiting.pop(i, None)
            result: RunResult = payload["result"]
            if result.status != "ok" and not result.reason.startswith("transport_abort"):
                self._fail(result.reason, self.ids[i], "run_failed")
        elif kind == "crashed":
            self.live.discard(i)
            self.waiting.pop(i, None)
            self._fail(
                f"process of {self.ids[i]} crashed: {str(msg[1])[-800:]}",
                self.ids[i],
                "process_crashed",
            )

    def _gather(self, timeout_s: float) -> bool:
        """Read one message from every live process not yet waiting; False on timeout."""
        for i in list(self.waiting):
            if not self.procs[i].is_alive():
                self._recv(i)
        need = [i for i in self.live if i not in self.waiting]
        if not need:
            return True
        ready = wait(
            [self.conns[i] for i in need] + [self.procs[i].sentinel for i in need],
            timeout=timeout_s,
        )
        if not ready:
            return False
        for i in need:
            if self.conns[i] in ready or self.procs[i].sentinel in ready:
                msg = self._recv(i)
                if msg is not None:
                    self._handle(i, msg)
        return True

    def run(self) -> None:
        while self.live and self.failure is None:
            if not self._gather(self.timeout_s):
                silent = sorted(self.ids[i] for i in self.live if i not in self.waiting)
                self._fail(f"processes {silent} gave no sign of life within {self.timeout_s} s")
                break
            if self.failure is not None or not self.live or set(self.waiting) != self.live:
                continue
            ticks = set(self.waiting.values())
            if len(ticks) != 1:
                self._fail(f"processes out of step: ticks {sorted(ticks)}")
                break
            self.last_tick = ticks.pop()
            if self.on_sync is not None:
                self.on_sync(self.last_tick, dict(self.pids))
            self.waiting.clear()
            for i in sorted(self.live):
                try:
                    self.conns[i].send(("go", self.sent_to[:, i].tolist()))
                except OSError:  # died since its last report: found by the next gather
                    self.waiting[i] = self.last_tick

    def shutdown(self) -> None:
        """After a failure: abort every live process, collect what it logged, then clean up."""
        deadline = time.monotonic() + self.timeout_s
        reason = f"aborted by the coordinator: {self.failure}"
        for i in sorted(self.live - self.started):  # still starting: told to stop, nothing logged
            try:
                self.conns[i].send(("abort", reason))
            except OSError:
                pass
            self.live.discard(i)
        while self.live and time.monotonic() < deadline:
            for i in list(self.waiting):
                try:
                    self.conns[i].send(("abort", reason))
                except OSError:
                    pass
                self.waiting.pop(i, None)
            if not self._gather(max(0.0, deadline - time.monotonic())):
                break
        for i in sorted(self.live):
            self._fail(
                f"process of {self.ids[i]} did not hand in its log; terminated",
                self.ids[i],
                "process_terminated",
            )
        for p in self.procs:
            p.join(timeout=5.0)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5.0)
        for c in self.conns:
            c.close()


def _merge(scenario: Scenario, clock: _Clock, wall_time_s: float) -> RunResult:
    """One N-aircraft RunResult from the per-process results (missing ones are NaN)."""
    n = scenario.n_agents
    # in fleet order, not in the order the processes finished: sums and event order
    # must not depend on the scheduler
    results: dict[int, RunResult] = {i: clock.payloads[i]["result"] for i in sorted(clock.payloads)}
    lengths = [len(r.t_s) for r in results.values()]
    t_count = max(lengths, default=0)
    longest = max(results.values(), key=lambda r: len(r.t_s)) if results else None
    t_s = longest.t_s.copy() if longest is not None else np.zeros(0)

    def stack(name: str, fill: float | bool) -> np.ndarray:
        sample = getattr(longest, name) if longest is not None else np.zeros((0, 1))
        shape = (t_count, n, *sample.shape[2:])
        out = np.full(shape, fill, dtype=sample.dtype if sample.size else float)
        for i, r in results.items():
            a = getattr(r, name)[:, 0]
            if len(a):
                out[: len(a), i] = a
                out[len(a) :, i] = a[-1]
        return out

    active = stack("active", False)
    for i, r in results.items():
        active[len(r.t_s) :, i] = False
    lyapunov = np.zeros(t_count)
    for r in results.values():
        lyap = np.asarray(r.lyapunov, dtype=float)
        lyapunov[: len(lyap)] += np.nan_to_num(lyap)
    guard = np.zeros(n, dtype=int)
    captured = np.full(n, np.nan)
    capture_radius = np.full(n, np.nan)
    has_capture = False
    stats = [LinkStatistics() for _ in range(n)]
    events = list(clock.events)
    tlog_packets: list[tuple[int, int, int, bytes]] = []
    for i, r in results.items():
        guard[i] = int(r.guard_activations[0])
        captured[i] = float(r.captured_at_s[0])
        if r.capture_radius_m is not None:
            has_capture = True
            capture_radius[i] = float(r.capture_radius_m[0])
        if r.link_stats:
            s = r.link_stats[0]
            stats[i] = LinkStatistics(
                s.sent, s.delivered, s.dropped, s.rejected, s.track_age_sum_s, s.track_age_samples
            )
        events.extend(r.events)
        tlog_packets.extend(_split_tlog(clock.payloads[i]["tlog"], i))
    for sender in sorted(clock.payloads):  # losses are counted by the sender
        for i, k in enumerate(clock.payloads[sender]["dropped_to"]):
            stats[i].dropped += int(k)
    tlog_packets.sort(key=lambda x: (x[0], x[1], x[2]))
    tlog = b"".join(struct.pack(">Q", stamp) + packet for stamp, _, _, packet in tlog_packets)
    diagnostics: dict[str, np.ndarray] = {}
    if longest is not None:
        for key in longest.model_diagnostics:
            d = np.full((t_count, n), np.nan)
            for i, r in results.items():
                col = r.model_diagnostics.get(key)
                if col is not None and len(col):
                    d[: len(col), i] = col[:, 0]
            diagnostics[key] = d
    status = "ok" if clock.failure is None and len(results) == n else "failed"
    reason = "" if status == "ok" else (clock.failure or "a process did not report")
    return RunResult(
        scenario=scenario,
        t_s=t_s,
        position_m=stack("position_m", np.nan),
        orientation_rad=stack("orientation_rad", np.nan),
        speed_mps=stack("speed_mps", np.nan),
        u_mps=stack("u_mps", np.nan),
        omega_radps=stack("omega_radps", np.nan),
        omega_feedforward_radps=stack("omega_feedforward_radps", np.nan),
        phi=stack("phi", np.nan),
        lyapunov=lyapunov,
        active=active,
        saturated=stack("saturated", False),
        guard_active=stack("guard_active", False),
        guard_activations=guard,
        captured_at_s=captured,
        events=sorted(events, key=lambda e: e.t_s),
        status=status,
        reason=reason,
        wall_time_s=wall_time_s,
        link_stats=stats,
        tlog=tlog,
        surveillance_details={"kind": "mavlink", "transport": "udp", "tlog_bytes": len(tlog)},
        capture_radius_m=capture_radius if has_capture else None,
        model_diagnostics=diagnostics,
    )


def _split_tlog(data: bytes, sender: int) -> list[tuple[int, int, int, bytes]]:
    """(stamp, sender, order, packet) of every packet of a process's own tlog."""
    return [(stamp, sender, k, packet) for k, (stamp, packet) in enumerate(split_tlog(data))]
