"""The simulation loop: surveillance -> planner per aircraft -> flight model -> log.

Construct, then :meth:`Simulation.run`, then write files
(:func:`atm_dnf.run.folder.write_run_folder`): three separate calls. All
state lives in the Simulation instance; time is ``tick / physics_hz``, never an
accumulated float. Rates divide ``physics_hz`` (the loader checks it).

Each physics tick:

1. ``surveillance.update`` sees the truth (it broadcasts when due);
2. on planner ticks each aircraft's Observation (own state, own goal, its
   track row) goes through the planner; commands are held until the next
   planner tick; captured aircraft (flyable policy) leave or fly on. Ideal
   surveillance hands over the truth its tracks copy
   (:meth:`~atm_dnf.surveillance.tracks.Surveillance.truth_tracks`), and the
   neighbour slots are gathered from it without the (N, N) track table;
3. on log ticks the state, commands, Phi_i and V are stored in preallocated
   buffers;
4. the flight model advances one physics step.

A :class:`~atm_dnf.dynamics.base.FlightModelFailure` stops the run: the
result keeps what was logged, with ``status = "failed"`` and the reason.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from atm_dnf.dynamics.base import FlightModel, FlightModelFailure
from atm_dnf.planners.observation import ObservationBuilder, Planner, PlanOutput
from atm_dnf.run.capture import CaptureRule, hold_goal_commands
from atm_dnf.run.factory import (
    agent_radii,
    make_envelope,
    make_flight_model,
    make_planner,
    make_surveillance,
)
from atm_dnf.run.monitor_kernel import (
    CROSSING_ANY,
    EPISODE_ENDED,
    FLOAT_ROWS,
    GUARD_ANY,
    INT_ROWS,
    planner_tick_counts,
    stale_track_counts,
)
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import (
    BoolArray,
    Commands,
    Envelope,
    FleetState,
    FloatArray,
    forward_unit_vector,
)
from atm_dnf.surveillance.tracks import LinkStatistics, Surveillance


@dataclass(frozen=True)
class RunEvent:
    """One line of ``events.csv``: something that happened at ``t_s`` [s]."""

    t_s: float
    agent: str
    kind: str
    detail: str


def surveillance_record(surveillance: Surveillance) -> tuple[bytes | None, dict[str, Any] | None]:
    """(tlog bytes or None, description) of a surveillance at the end of a run.

    The one place the run asks the surveillance object for its recording; the
    :class:`RunResult` keeps plain data only.
    """
    # Every MAVLink tlog holds at least the heartbeats of t = 0; ideal surveillance records
    # nothing, and its run folder has no traffic.tlog.
    return surveillance.tlog_bytes() or None, surveillance.describe()


@dataclass
class RunResult:
    """Everything a run logged, at the log rate (T samples, N aircraft).

    Attributes
    ----------
    scenario : Scenario
    t_s : ndarray, shape (T,)
    position_m : ndarray, shape (T, N, 3)
        NED [m].
    orientation_rad : ndarray, shape (T, N, 3)
        (bank, elevation, azimuth) [rad].
    speed_mps : ndarray, shape (T, N)
        Achieved speed [m/s].
    u_mps : ndarray, shape (T, N)
        Commanded speed [m/s] (after policy clamps, before envelope clipping).
    omega_radps : ndarray, shape (T, N, 3)
        Commanded rates [rad/s].
    phi : ndarray, shape (T, N)
        Phi_i (NaN for planners without a potential).
    lyapunov : ndarray, shape (T,)
        V of eq. (6) over the active aircraft.
    active : ndarray of bool, shape (T, N)
    saturated : ndarray of bool, shape (T, N)
        Any envelope limit clipped the command since the previous log sample.
    guard_active : ndarray of bool, shape (T, N)
        The speed bound of the P_i -> 0 guard clipped the command since the
        previous log sample.
    guard_activations : ndarray of int, shape (N,)
        Planner ticks at which the guard clipped u.
    captured_at_s : ndarray, shape (N,)
        Capture time [s] (flyable policy), NaN if never.
    events : list of RunEvent
    status : str
        ``"ok"`` or ``"failed"``.
    reason : str
    wall_time_s : float
    link_stats : list of LinkStatistics
    tlog : bytes or None
        Every packet the surveillance transmitted, in .tlog format
        (``traffic.tlog``); None for surveillance that sends no packets.
    surveillance_details : dict or None
        What the surveillance reported of itself at the end of the run (kind,
        settings, totals), for the manifest; None if it reports nothing.
    capture_radius_m : ndarray, shape (N,), or None
        Capture radii of the flyable policy.
    model_diagnostics : dict of str to ndarray, shape (T, N)
        The flight model's :meth:`~atm_dnf.dynamics.base.FlightModel.diagnostics`
        at every log sample (JSBSim: autopilot references and flown commands).
    planner_trace : dict or None
        What the monitors need at every planner tick (V, guard, goal-plane
        crossings) and per physics step (limits): the fields of
        :class:`PlannerTrace` as a plain table (``PlannerTrace(**planner_trace)``);
        None for a result built without a simulation.
    omega_feedforward_radps : ndarray, shape (T, N, 3), or None
        The feed-forward part of ``omega_radps`` at each log sample [rad/s] (the DNF's
        d/dt phi_hat; zero for the baselines); the feedback part is the rest. None for a
        result built without it (older code paths).
    """

    scenario: Scenario
    t_s: FloatArray
    position_m: FloatArray
    orientation_rad: FloatArray
    speed_mps: FloatArray
    u_mps: FloatArray
    omega_radps: FloatArray
    phi: FloatArray
    lyapunov: FloatArray
    active: BoolArray
    saturated: BoolArray
    guard_active: BoolArray
    guard_activations: np.ndarray
    captured_at_s: FloatArray
    events: list[RunEvent] = field(default_factory=list)
    status: str = "ok"
    reason: str = ""
    wall_time_s: float = 0.0
    link_stats: list[LinkStatistics] = field(default_factory=list)
    tlog: bytes | None = None
    surveillance_details: dict[str, Any] | None = None
    capture_radius_m: FloatArray | None = None
    model_diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    planner_trace: dict[str, Any] | None = None
    omega_feedforward_radps: FloatArray | None = None

    @property
    def agent_ids(self) -> list[str]:
        """Agent names in index order."""
        return [a.id for a in self.scenario.agents]


CHATTER_GAP_TICKS = 10
"""Goal-plane crossings at most this many planner ticks apart belong to one episode."""
CHATTER_MIN_CROSSINGS = 3
"""An episode of at least this many crossings is chattering."""


@dataclass
class PlannerTrace:
    """Monitor data of a run: P planner ticks, N aircraft (plain data).

    Attributes
    ----------
    t_s : ndarray, shape (P,)
        Planner tick times [s].
    lyapunov : ndarray, shape (P,)
        V of eq. (6) over the active aircraft at each planner tick.
    guard_any : ndarray of bool, shape (P,)
        Some active aircraft's speed guard clipped u at the tick.
    crossing_any : ndarray of bool, shape (P,)
        Some active aircraft's sgn(p_i) differs from the previous tick's
        (p_i = (q_i - q_goal) . J(goal attitude)); False at the first tick.
    active_ticks, guard_ticks, stale_ticks : ndarray of int, shape (N,)
        Planner ticks at which the aircraft was active / its guard clipped u /
        one of its neighbour tracks was older than one planner period or
        missing (MAVLink surveillance; 0 with ideal surveillance).
    active_steps, limited_steps : ndarray of int, shape (N,)
        Physics steps flown active / with the held u on a speed bound of the
        envelope (forward-only clamp) or any envelope limit clipping a command.
    crossings, chatter_episodes : ndarray of int, shape (N,)
        Goal-plane crossings (sgn(p_i) flips between planner ticks) and
        chattering episodes (:data:`CHATTER_MIN_CROSSINGS` or more crossings,
        each within :data:`CHATTER_GAP_TICKS` ticks of the previous one).
    planner_period_s : float
    """

    t_s: FloatArray
    lyapunov: FloatArray
    guard_any: BoolArray
    crossing_any: BoolArray
    active_ticks: np.ndarray
    guard_ticks: np.ndarray
    stale_ticks: np.ndarray
    active_steps: np.ndarray
    limited_steps: np.ndarray
    crossings: np.ndarray
    chatter_episodes: np.ndarray
    planner_period_s: float


class _MonitorAccumulator:
    """Cheap per-tick accumulators of :class:`PlannerTrace` and of the guard episodes.

    Parameters
    ----------
    n_ticks : int
        Planner ticks the run can have (buffers are preallocated).
    goal_m : (N, 3); goal_dir : (N, 3) J(goal attitude); planner_period_s : float
    speed_bounds : (lo, hi) arrays (N,) of the envelope, or None (paper policy)
    """

    def __init__(
        self,
        n_ticks: int,
        goal_m: FloatArray,
        goal_dir: FloatArray,
        planner_period_s: float,
        speed_bounds: tuple[FloatArray, FloatArray] | None,
    ) -> None:
        n = goal_m.shape[0]
        self.goal_m, self.goal_dir = goal_m, goal_dir
        self.period = planner_period_s
        self.bounds = speed_bounds
        self._lo, self._hi = speed_bounds if speed_bounds is not None else (goal_m[:, 0],) * 2
        self.t = np.full(n_ticks, np.nan)
        self.v = np.full(n_ticks, np.nan)
        self.guard_any = np.zeros(n_ticks, dtype=bool)
        self.crossing_any = np.zeros(n_ticks, dtype=bool)
        self.k = 0
        # The counters, updated in place by one compiled call per planner tick
        # (monitor_kernel.planner_tick_counts); the named attributes are views of rows.
        self._ints = np.zeros((len(INT_ROWS), n), dtype=np.int64)
        self._floats = np.full((len(FLOAT_ROWS), n), np.nan)
        (
            self.active_ticks,
            self.guard_ticks,
            self.crossings,
            self.run_len,
            self.chatter_episodes,
            self.last_cross,
            self.guard_ep_ticks,
            self.guard_last_k,
        ) = self._ints
        self.last_cross.fill(-(10**9))
        self.guard_start, self.guard_last_t = self._floats
        self.stale_ticks = np.zeros(n, dtype=np.int64)
        self.active_steps = np.zeros(n, dtype=np.int64)
        self.limited_steps = np.zeros(n, dtype=np.int64)
        self.sign = np.zeros(n, dtype=bool)
        self._has_sign = False
        self.clamped = np.zeros(n, dtype=bool)
        self._ending = np.zeros(n, dtype=bool)

    def planner_tick(
        self,
        t: float,
        state: FleetState,
        u: FloatArray,
        guard: BoolArray,
        v_terms: FloatArray,
        v_sum: float | None = None,
    ) -> list[tuple[float, int, float, int]]:
        """Record one planner tick; return the guard episodes that ended.

        ``v_sum`` is V, the sum of ``v_terms`` over the active aircraft
        (:func:`fleet_lyapunov`), when the caller has it already.

        Returns
        -------
        list of (start [s], agent index, duration [s], guard ticks)
        """
        k, active = self.k, state.active
        flags = planner_tick_counts(
            k,
            t,
            active,
            guard,
            state.position_m,
            self.goal_m,
            self.goal_dir,
            self.sign,
            self._has_sign,
            self._ints,
            self._floats,
            u,
            self._lo,
            self._hi,
            self.bounds is not None,
            self.clamped,
            self._ending,
            CHATTER_GAP_TICKS,
            CHATTER_MIN_CROSSINGS,
        )
        self._has_sign = True
        if k < len(self.t):
            self.t[k] = t
            self.v[k] = fleet_lyapunov(active, v_terms) if v_sum is None else v_sum
            self.guard_any[k] = bool(flags & GUARD_ANY)
            if flags & CROSSING_ANY:
                self.crossing_any[k] = True
        self.k = k + 1
        if not flags & EPISODE_ENDED:
            return []
        return self._close(np.flatnonzero(self._ending))

    def _close(self, agents: np.ndarray) -> list[tuple[float, int, float, int]]:
        out = []
        for i in agents:
            start = float(self.guard_start[i])
            duration = float(self.guard_last_t[i]) + self.period - start
            out.append((start, int(i), duration, int(self.guard_ep_ticks[i])))
        self.guard_start[agents] = np.nan
        return out

    def open_guard_episodes(self) -> list[tuple[float, int, float, int]]:
        """Guard episodes still open at the end of the run."""
        return self._close(np.flatnonzero(~np.isnan(self.guard_start)))

    def note_tracks(self, age_s: FloatArray, valid: BoolArray, active: BoolArray) -> None:
        """Neighbour tracks of the fleet older than one planner period, or missing."""
        stale_track_counts(age_s, valid, active, self.period + 1e-9, self.stale_ticks)

    def physics_step(self, active: BoolArray, saturated: BoolArray) -> None:
        """One physics step flown: count it, and whether a limit was active."""
        self.active_steps += active
        self.limited_steps += active & (self.clamped | saturated)

    def trace(self) -> PlannerTrace:
        k = self.k
        return PlannerTrace(
            t_s=self.t[:k],
            lyapunov=self.v[:k],
            guard_any=self.guard_any[:k],
            crossing_any=self.crossing_any[:k],
            active_ticks=self.active_ticks,
            guard_ticks=self.guard_ticks,
            stale_ticks=self.stale_ticks,
            active_steps=self.active_steps,
            limited_steps=self.limited_steps,
            crossings=self.crossings,
            chatter_episodes=self.chatter_episodes,
            planner_period_s=self.period,
        )


def fleet_lyapunov(active: BoolArray, v_terms: FloatArray) -> float:
    """V = the sum of V_i over the active aircraft (``active``, ``v_terms``: shape (N,))."""
    return float(np.add.reduce(np.where(active, v_terms, 0.0)))


def _guard_event(start_s: float, agent: str, duration_s: float, ticks: int) -> RunEvent:
    """One ``speed_guard`` event: an episode, at its first guard tick, with its duration."""
    detail = f"|u| bound hit for {duration_s:.6g} s (at {ticks} planner ticks of it)"
    return RunEvent(start_s, agent, "speed_guard", detail)


def initial_fleet_state(scenario: Scenario, envelope: Envelope | None) -> FleetState:
    """The start state of every aircraft (speed: given, else cruise, else 0)."""
    n = scenario.n_agents
    speed = np.zeros(n)
    for i, agent in enumerate(scenario.agents):
        if agent.speed_mps is not None:
            speed[i] = agent.speed_mps
        elif envelope is not None:
            speed[i] = envelope.cruise_speed_mps[i]
    return FleetState(
        position_m=np.array([a.position_m for a in scenario.agents], dtype=float).reshape(n, 3),
        orientation_rad=np.array([a.attitude_rad for a in scenario.agents], dtype=float).reshape(
            n, 3
        ),
        speed_mps=speed,
        active=np.ones(n, dtype=bool),
    )


class Simulation:
    """One run of one scenario.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    flight_model, surveillance, planner : optional
        Replace the parts the scenario would build (tests, the open-loop
        replay, baselines).
    on_log : callable(t_s), optional
        Called at every log sample with the simulated time [s] (progress bars).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        flight_model: FlightModel | None = None,
        surveillance: Surveillance | None = None,
        planner: Planner | None = None,
        on_log: Callable[[float], None] | None = None,
    ) -> None:
        self.scenario = scenario
        self.on_log = on_log
        self.envelope = make_envelope(scenario)
        self.flight_model = (
            flight_model if flight_model is not None else make_flight_model(scenario)
        )
        self.surveillance = (
            surveillance if surveillance is not None else make_surveillance(scenario)
        )
        self.planner = planner if planner is not None else make_planner(scenario)
        sim = scenario.simulation
        self.physics_hz = sim.physics_hz
        self.n_ticks = round(sim.duration_s * sim.physics_hz)
        self.planner_every = sim.physics_hz // sim.planner_hz
        self.log_every = sim.physics_hz // sim.log_hz
        self.radius_m = agent_radii(scenario)
        self.goal_m = np.array([a.goal_m for a in scenario.agents], dtype=float).reshape(-1, 3)
        self.goal_attitude_rad = np.array(
            [a.goal_attitude_rad for a in scenario.agents], dtype=float
        ).reshape(-1, 2)
        self.capture = CaptureRule.from_scenario(scenario, self.envelope)
        self.goal_dir = forward_unit_vector(
            self.goal_attitude_rad[:, 0], self.goal_attitude_rad[:, 1]
        ).reshape(-1, 3)

    def run(self) -> RunResult:
        """Run to the scenario's duration (or until a failure) and return the log."""
        started = time.perf_counter()
        n = self.scenario.n_agents
        n_log = self.n_ticks // self.log_every + 1
        buf = _LogBuffers(n_log, n)
        env = self.envelope
        monitor = _MonitorAccumulator(
            self.n_ticks // self.planner_every + 1,
            self.goal_m,
            self.goal_dir,
            self.planner_every / self.physics_hz,
            None if env is None else (env.min_speed_mps, env.max_speed_mps),
        )
        run = _RunProgress.start(n, [a.id for a in self.scenario.agents], monitor)
        events, ids = run.events, run.ids
        status, reason = "ok", ""
        try:
            self._loop(buf, run)
        except FlightModelFailure as failure:
            status = "failed"
            agent = ids[failure.agent] if 0 <= failure.agent < n else ""
            reason = f"{failure.kind}: {agent}: {failure.detail}"
            t_fail = buf.last_t() if buf.count else 0.0
            events.append(RunEvent(t_fail, agent, failure.kind, failure.detail))
        finally:
            self.flight_model.close()
        for start, i, duration, ticks in monitor.open_guard_episodes():
            events.append(_guard_event(start, ids[i], duration, ticks))
        link_stats = self.surveillance.statistics()
        tlog, details = surveillance_record(self.surveillance)
        self.surveillance.close()
        return RunResult(
            scenario=self.scenario,
            **buf.arrays(),
            guard_activations=run.guard_count,
            captured_at_s=run.captured_at,
            events=sorted(events, key=lambda e: e.t_s),
            status=status,
            reason=reason,
            wall_time_s=time.perf_counter() - started,
            link_stats=link_stats,
            tlog=tlog,
            surveillance_details=details,
            capture_radius_m=None if self.capture is None else self.capture.radius_m,
            model_diagnostics=buf.diagnostics_arrays(),
            planner_trace=dataclasses.asdict(monitor.trace()),
        )

    def _loop(self, buf: _LogBuffers, run: _RunProgress) -> None:
        """The physics ticks: surveillance, planner and log when due, one model step.

        Everything read per tick is bound to a local name first: on a tick with
        nothing due, the loop costs a surveillance update, two remainders and
        the flight model's step.
        """
        n = self.scenario.n_agents
        physics_hz, n_ticks = self.physics_hz, self.n_ticks
        planner_every, log_every = self.planner_every, self.log_every
        stop_when_all_arrived = self.scenario.simulation.stop_when_all_arrived
        surveillance, flight_model = self.surveillance, self.flight_model
        builder = ObservationBuilder(
            self.radius_m,
            self.goal_m,
            self.goal_attitude_rad,
            self.envelope,
            self.planner.neighbour_radius_m,
        )
        commands = Commands.zeros(n)
        dt = 1.0 / physics_hz
        events, ids = run.events, run.ids
        saturated_since_log = run.saturated_since_log
        monitor = run.monitor
        state = flight_model.reset(initial_fleet_state(self.scenario, self.envelope))
        surveillance.reset(state, 0.0)
        for tick in range(n_ticks + 1):
            t = tick / physics_hz
            surveillance.update(tick, t, state)
            for ev in surveillance.drain_events():
                events.append(
                    RunEvent(ev.t_s, ids[ev.agent] if ev.agent >= 0 else "", ev.kind, ev.detail)
                )
            planned = tick % planner_every == 0
            if planned:
                state, commands = self._plan_tick(t, state, builder, run)
            if tick % log_every == 0:
                buf.store(
                    tick // log_every,
                    t,
                    state,
                    commands,
                    run.phi,
                    run.v_terms,
                    saturated_since_log,
                    run.guard_since_log,
                    run.omega_feedforward,
                    run.v_sum if planned else None,  # V of this state, if just planned
                )
                buf.store_diagnostics(tick // log_every, flight_model.diagnostics())
                saturated_since_log.fill(False)
                run.guard_since_log.fill(False)
                if self.on_log is not None:
                    self.on_log(t)
            if tick == n_ticks:
                break
            if stop_when_all_arrived and not state.active.any():
                events.append(RunEvent(t, "", "all_left", "every aircraft has left the encounter"))
                break
            active_before = state.active
            state = flight_model.step(commands, dt)
            saturated_since_log |= flight_model.last_saturated
            monitor.physics_step(active_before, flight_model.last_saturated)

    def _plan_tick(
        self, t: float, state: FleetState, builder: ObservationBuilder, run: _RunProgress
    ) -> tuple[FleetState, Commands]:
        """One planner tick at ``t`` [s]: observations, plan, capture; the held commands."""
        truth_tracks = self.surveillance.truth_tracks(t)
        if truth_tracks is None:
            tracks = self.surveillance.tracks(t)
            obs = builder.from_tracks(state, tracks)
            run.monitor.note_tracks(tracks.age_s, tracks.valid, state.active)
        else:
            obs = builder.from_truth(state, truth_tracks.truth, truth_tracks.radius_m)
        out = self.planner.plan(obs)
        guard = out.guard_active & state.active
        run.guard_count += guard
        run.guard_since_log |= guard
        run.phi, run.v_terms = out.phi, out.lyapunov_terms
        state, u, omega = self._apply_capture(t, state, out.u_mps, out.omega_radps, run)
        run.omega_feedforward = _held_feedforward(out, omega)
        run.v_sum = fleet_lyapunov(state.active, out.lyapunov_terms)
        episodes = run.monitor.planner_tick(t, state, u, guard, out.lyapunov_terms, run.v_sum)
        for start, i, duration, ticks in episodes:
            run.events.append(_guard_event(start, run.ids[i], duration, ticks))
        return state, Commands(np.asarray(u, dtype=float), np.asarray(omega, dtype=float))

    def _apply_capture(
        self, t: float, state: FleetState, u: FloatArray, omega: FloatArray, run: _RunProgress
    ) -> tuple[FleetState, FloatArray, FloatArray]:
        """Flyable policy: detect capture, then leave or hold the goal course."""
        if self.capture is None:
            return state, u, omega
        inside = self.capture.captured(state, self.goal_m, self.goal_attitude_rad)
        if run.n_captured == 0 and not inside.any():  # nobody captured, now or before
            return state, u, omega
        captured_at = run.captured_at
        newly = inside & np.isnan(captured_at)
        any_new = bool(newly.any())
        for i in np.flatnonzero(newly):
            captured_at[i] = t
            run.n_captured += 1
            run.events.append(
                RunEvent(
                    t,
                    run.ids[i],
                    "captured",
                    f"within {self.capture.radius_m[i]:.1f} m of its goal",
                )
            )
        done = ~np.isnan(captured_at)
        hold_u, hold_omega = hold_goal_commands(
            state, self.goal_attitude_rad, self.envelope, self.capture
        )
        u = np.where(done, hold_u, u)
        omega = np.where(done[:, None], hold_omega, omega)
        if self.capture.after_capture == "leave" and any_new:
            active = state.active & ~done
            state = dataclasses.replace(state, active=active)
            self.flight_model.set_active(active)
        return state, u, omega


@dataclass
class _RunProgress:
    """What a run accumulates besides the log buffers (N aircraft).

    Attributes
    ----------
    ids : list of str
        Agent names in index order.
    events : list of RunEvent
    guard_count : ndarray of int, shape (N,)
        Planner ticks at which the speed guard clipped u.
    captured_at : ndarray, shape (N,)
        Capture times [s], NaN until captured.
    phi, v_terms : ndarray, shape (N,)
        Phi_i and V_i of the last planner tick (NaN before the first).
    saturated_since_log, guard_since_log : ndarray of bool, shape (N,)
        Envelope or guard clipping since the previous log sample.
    n_captured : int
        Aircraft captured so far (the finite entries of ``captured_at``).
    monitor : _MonitorAccumulator
        The monitors' accumulators.
    omega_feedforward : ndarray, shape (N, 3)
        Feed-forward part of the held omega command [rad/s] (0 before the first tick).
    v_sum : float
        V of the last planner tick, over the aircraft active after it (NaN before).
    """

    ids: list[str]
    events: list[RunEvent]
    guard_count: np.ndarray
    captured_at: FloatArray
    phi: FloatArray
    v_terms: FloatArray
    saturated_since_log: BoolArray
    guard_since_log: BoolArray
    monitor: _MonitorAccumulator
    omega_feedforward: FloatArray
    n_captured: int = 0
    v_sum: float = math.nan

    @staticmethod
    def start(n: int, ids: list[str], monitor: _MonitorAccumulator) -> _RunProgress:
        """Nothing accumulated yet, for ``n`` aircraft named ``ids``."""
        return _RunProgress(
            ids=ids,
            events=[],
            guard_count=np.zeros(n, dtype=int),
            captured_at=np.full(n, np.nan),
            phi=np.full(n, np.nan),
            v_terms=np.full(n, np.nan),
            saturated_since_log=np.zeros(n, dtype=bool),
            guard_since_log=np.zeros(n, dtype=bool),
            monitor=monitor,
            omega_feedforward=np.zeros((n, 3)),
        )


def _held_feedforward(out: PlanOutput, omega_held: FloatArray) -> FloatArray:
    """Feed-forward part of the held omega (N, 3) [rad/s]: the planner's, zero without one
    and on the rows the capture rule replaced (those fly the hold-goal law, all feedback)."""
    if out.omega_feedforward_radps is None:
        return np.zeros_like(omega_held)
    if omega_held is out.omega_radps:  # no row replaced
        return out.omega_feedforward_radps.copy()
    replaced = np.any(omega_held != out.omega_radps, axis=1)
    return np.where(replaced[:, None], 0.0, out.omega_feedforward_radps)


class _LogBuffers:
    """Preallocated log arrays, filled at the log rate."""

    def __init__(self, n_samples: int, n_agents: int) -> None:
        self.t = np.full(n_samples, np.nan)
        self.pos = np.full((n_samples, n_agents, 3), np.nan)
        self.ori = np.full((n_samples, n_agents, 3), np.nan)
        self.speed = np.full((n_samples, n_agents), np.nan)
        self.u = np.full((n_samples, n_agents), np.nan)
        self.omega = np.full((n_samples, n_agents, 3), np.nan)
        self.omega_ff = np.full((n_samples, n_agents, 3), np.nan)
        self.phi = np.full((n_samples, n_agents), np.nan)
        self.v = np.full(n_samples, np.nan)
        self.active = np.zeros((n_samples, n_agents), dtype=bool)
        self.saturated = np.zeros((n_samples, n_agents), dtype=bool)
        self.guard = np.zeros((n_samples, n_agents), dtype=bool)
        self.diag: dict[str, np.ndarray] = {}
        self.count = 0

    def store_diagnostics(self, k: int, values: dict[str, np.ndarray]) -> None:
        """Store the flight model's diagnostics of sample k (buffers made on first use)."""
        for name, value in values.items():
            if name not in self.diag:
                fill = False if value.dtype == bool else np.nan
                self.diag[name] = np.full((self.t.shape[0], *value.shape), fill, dtype=value.dtype)
            self.diag[name][k] = value

    def diagnostics_arrays(self) -> dict[str, np.ndarray]:
        return {name: arr[: self.count] for name, arr in self.diag.items()}

    def store(
        self,
        k: int,
        t: float,
        state: FleetState,
        commands: Commands,
        phi: FloatArray,
        v_terms: FloatArray,
        saturated: BoolArray,
        guard: BoolArray,
        omega_feedforward: FloatArray,
        lyapunov: float | None = None,
    ) -> None:
        """Store log sample k; ``lyapunov`` is V when the caller has it already."""
        self.t[k] = t
        self.pos[k] = state.position_m
        self.ori[k] = state.orientation_rad
        self.speed[k] = state.speed_mps
        self.u[k] = commands.u_mps
        self.omega[k] = commands.omega_radps
        self.omega_ff[k] = omega_feedforward
        self.phi[k] = phi
        self.v[k] = fleet_lyapunov(state.active, v_terms) if lyapunov is None else lyapunov
        self.active[k] = state.active
        self.saturated[k] = saturated
        self.guard[k] = guard
        self.count = k + 1

    def last_t(self) -> float:
        return float(self.t[self.count - 1]) if self.count else 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        c = self.count
        return {
            "t_s": self.t[:c],
            "position_m": self.pos[:c],
            "orientation_rad": self.ori[:c],
            "speed_mps": self.speed[:c],
            "u_mps": self.u[:c],
            "omega_radps": self.omega[:c],
            "omega_feedforward_radps": self.omega_ff[:c],
            "phi": self.phi[:c],
            "lyapunov": self.v[:c],
            "active": self.active[:c],
            "saturated": self.saturated[:c],
            "guard_active": self.guard[:c],
        }
