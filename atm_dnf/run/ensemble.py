"""Several encounters flown as one vectorised simulation, each bit-identical to flying it alone.

An *ensemble* is E encounters (scenarios) whose agents are stacked into one fleet
of N = sum(n_e) aircraft: one kinematic flight model steps them all, one planner
call plans them all. Agents of different encounters never see each other: agent
i's neighbour list holds the other active agents of its own encounter only (a
block-diagonal CSR list, in the order flying the encounter alone gives), so
every per-agent number is computed from the same inputs in the same order as
alone. What the lone loop reduces over the fleet (V of eq. (6), "some agent's
guard", "some agent crossed its goal plane", "every agent has left") is reduced
per encounter, over a (E_n, n) block per encounter size n, which numpy sums row
by row exactly as it sums each encounter's (n,) vector alone.

Each encounter stops where flying it alone would have (its own duration, or
``stop_when_all_arrived`` once its agents are inactive); its log, monitors,
events and :class:`~atm_dnf.run.simulation.RunResult` are its own, taken at its
stop. Its agents fly on (unlogged, unseen) until the ensemble's last encounter
stops.

What packs (:func:`ensemble_key`): kinematic model, ``paper`` or ``flyable`` speed
policy, ideal surveillance, the same physics / planner / log rates, world radius,
``[planner]`` table and (flyable) ``after_capture`` (the kernels and the capture
rule take these as scalars), and a planner that lists every neighbour (no sensing
radius, so no k-d tree search whose pairs would span encounters) or none (a
neighbour radius of 0: "none" ignores traffic, so its lists are left empty).
Anything else (6-DOF, MAVLink) flies alone.

Under the ``flyable`` policy everything else is per agent: the envelope (each
agent's profile; the kinematic model clips row by row, so encounters of
different aircraft pack), the speed bounds of the observations and monitors, the
capture radius, the capture times and events. Capture runs as in the lone loop:
captured agents fly the hold-goal commands (their feed-forward zeroed, in the
encounters that took the capture branch alone), and under ``"leave"`` they turn
inactive, so their encounter's pair lists, V and ``stop_when_all_arrived`` follow
exactly what flying it alone does.

A flight-model failure in any encounter stops the ensemble with
:class:`EnsembleFailure`; the caller then flies its encounters one by one (the
batch job does), so the failing run is recorded as alone and the others lose nothing.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.planners.observation import Observation, Planner, PlanOutput
from atm_dnf.run.capture import CaptureRule, hold_goal_commands
from atm_dnf.run.factory import agent_radii, make_envelope, make_planner, make_surveillance
from atm_dnf.run.simulation import (
    PlannerTrace,
    RunEvent,
    RunResult,
    _guard_event,
    _held_feedforward,
    _LogBuffers,
    _MonitorAccumulator,
    initial_fleet_state,
    surveillance_record,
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


class EnsembleFailure(RuntimeError):
    """A flight-model failure inside an ensemble: fly its encounters one by one."""


def ensemble_key(scenario: Scenario) -> Hashable | None:
    """What a scenario must share with others to fly in one ensemble; None: it flies alone.

    Two scenarios with equal keys pack (module docstring). The key holds the
    speed policy, (flyable) what a captured aircraft does, the rates, the world radius
    and the ``[planner]`` table; the model and surveillance are fixed by the
    conditions, and a sensing radius flies alone. It
    is read from the settings only (no planner is built: the batch's parent process
    never loads the compiled kernels); :class:`EnsembleSimulation` checks the
    planner's neighbour radius itself and refuses one it cannot honour.
    """
    sim = scenario.simulation
    if (
        sim.model != "kinematic"
        or sim.speed_policy not in ("paper", "flyable")
        or scenario.surveillance.kind != "ideal"
        or scenario.surveillance.intruders
    ):
        return None
    if scenario.planner.sensing_radius_m is not None:  # neighbours within a radius
        return None
    return (
        sim.speed_policy,
        sim.after_capture if sim.speed_policy == "flyable" else None,
        sim.physics_hz,
        sim.planner_hz,
        sim.log_hz,
        scenario.world.radius_m,
        scenario.planner,
    )


@dataclass(frozen=True)
class _Blocks:
    """Where each encounter's agents sit in the stacked fleet (E encounters, N agents).

    Attributes
    ----------
    start : ndarray of int, shape (E,)
        First agent of each encounter.
    size : ndarray of int, shape (E,)
        Agents of each encounter.
    encounter_of : ndarray of int, shape (N,)
        Encounter of each agent.
    groups : list of (ndarray (E_n,), ndarray (E_n, n))
        Per encounter size n: the encounters of that size and their agents, row by
        row (the blocks the per-encounter reductions run over).
    pair_rows, pair_cols : ndarray of int, shape (P,)
        Every (agent, other agent of its encounter), by agent then other agent.
    """

    start: np.ndarray
    size: np.ndarray
    encounter_of: np.ndarray
    groups: list[tuple[np.ndarray, np.ndarray]]
    pair_rows: np.ndarray
    pair_cols: np.ndarray

    @staticmethod
    def of(sizes: Sequence[int], pairs: bool = True) -> _Blocks:
        """Blocks of encounters of ``sizes`` agents; ``pairs=False``: no neighbour pairs."""
        size = np.asarray(sizes, dtype=np.int64)
        start = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
        encounter_of = np.repeat(np.arange(size.size), size)
        groups = []
        for n in sorted(set(size.tolist())):
            which = np.flatnonzero(size == n)
            groups.append((which, start[which][:, None] + np.arange(n)[None, :]))
        rows, cols = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        for s, n in zip(start.tolist(), size.tolist() if pairs else [], strict=False):
            i, j = np.nonzero(~np.eye(n, dtype=bool))  # row-major: by agent, then other
            rows.append(i + s)
            cols.append(j + s)
        return _Blocks(
            start,
            size,
            encounter_of,
            groups,
            np.concatenate(rows).astype(np.int64),
            np.concatenate(cols).astype(np.int64),
        )

    def sums(self, values: FloatArray, active: BoolArray) -> FloatArray:
        """Per encounter ``float(np.where(active, values, 0.0).sum())`` over its agents, (E,)."""
        masked = np.where(active, values, 0.0)
        out = np.empty(self.size.size)
        for which, agents in self.groups:
            out[which] = masked[agents].sum(axis=1)  # row by row: the bits of a (n,) sum
        return out

    def any(self, flags: BoolArray) -> BoolArray:
        """Per encounter: some agent's flag is set, (E,)."""
        out = np.zeros(self.size.size, dtype=bool)
        for which, agents in self.groups:
            out[which] = flags[agents].any(axis=1)
        return out


@dataclass
class _Stopped:
    """An encounter's accumulators at its stop (copies)."""

    count: int
    trace: PlannerTrace
    guard_count: np.ndarray
    events: list[RunEvent]
    captured_at: FloatArray


class EnsembleSimulation:
    """E compatible encounters (equal :func:`ensemble_key`) flown as one fleet.

    Parameters
    ----------
    scenarios : sequence of Scenario
        Validated scenarios with one common, non-None :func:`ensemble_key`.

    Raises
    ------
    ValueError
        The scenarios do not share one ensemble key.
    """

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        keys = {ensemble_key(s) for s in scenarios}
        if not scenarios or len(keys) != 1 or None in keys:
            raise ValueError("an ensemble needs scenarios with one common ensemble key")
        self.scenarios = list(scenarios)
        first = self.scenarios[0].simulation
        self.physics_hz = first.physics_hz
        self.planner_every = first.physics_hz // first.planner_hz
        self.log_every = first.physics_hz // first.log_hz
        self.n_ticks = np.array(
            [round(s.simulation.duration_s * self.physics_hz) for s in scenarios]
        )
        self.planner: Planner = make_planner(self.scenarios[0])
        if self.planner.neighbour_radius_m not in (None, 0.0):
            raise ValueError("an ensemble needs a planner that lists every track or none")
        no_traffic = self.planner.neighbour_radius_m == 0.0  # no track matters: empty lists
        self.blocks = _Blocks.of([s.n_agents for s in scenarios], pairs=not no_traffic)
        self.radius_m = np.concatenate([agent_radii(s) for s in scenarios])
        self.goal_m = np.concatenate(
            [np.array([a.goal_m for a in s.agents], dtype=float).reshape(-1, 3) for s in scenarios]
        )
        self.goal_attitude_rad = np.concatenate(
            [
                np.array([a.goal_attitude_rad for a in s.agents], dtype=float).reshape(-1, 2)
                for s in scenarios
            ]
        )
        self.goal_dir = forward_unit_vector(
            self.goal_attitude_rad[:, 0], self.goal_attitude_rad[:, 1]
        ).reshape(-1, 3)
        self.ids = [a.id for s in scenarios for a in s.agents]
        envelopes = [make_envelope(s) for s in self.scenarios]
        self._envelopes = envelopes
        self.envelope = _stacked_envelope(envelopes)
        self.capture = _stacked_capture(
            [CaptureRule.from_scenario(s, env) for s, env in zip(scenarios, envelopes, strict=True)]
        )

    def _initial_state(self) -> FleetState:
        parts = [
            initial_fleet_state(s, env)
            for s, env in zip(self.scenarios, self._envelopes, strict=True)
        ]
        return FleetState(
            position_m=np.concatenate([p.position_m for p in parts]),
            orientation_rad=np.concatenate([p.orientation_rad for p in parts]),
            speed_mps=np.concatenate([p.speed_mps for p in parts]),
            active=np.concatenate([p.active for p in parts]),
        )

    def _observation(self, state: FleetState) -> Observation:
        """Ideal tracks of the own encounter's active agents (``from_truth`` per encounter).

        ``nbr_track`` holds indices into the stacked fleet (no planner reads it); every
        other array holds, row by row, what the lone run's observation holds.
        """
        active = state.active
        rows, cols = self.blocks.pair_rows, self.blocks.pair_cols
        keep = active[rows] & active[cols]
        rows, cols = rows[keep], cols[keep]
        n = active.shape[0]
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        velocity = state.speed_mps[:, None] * forward_unit_vector(
            state.orientation_rad[:, 1], state.orientation_rad[:, 2]
        )
        nan = np.full(n, np.nan)
        env = self.envelope
        return Observation(
            position_m=state.position_m,
            orientation_rad=state.orientation_rad,
            speed_mps=state.speed_mps,
            radius_m=self.radius_m,
            goal_m=self.goal_m,
            goal_attitude_rad=self.goal_attitude_rad,
            nbr_indptr=indptr,
            nbr_track=cols,
            nbr_position_m=state.position_m[cols],
            nbr_velocity_mps=velocity[cols],
            nbr_radius_m=self.radius_m[cols],
            min_speed_mps=nan if env is None else env.min_speed_mps,
            max_speed_mps=nan if env is None else env.max_speed_mps,
        )

    def run(self) -> list[RunResult]:
        """Fly every encounter to its stop; one RunResult per encounter, in order.

        Raises
        ------
        EnsembleFailure
            The flight model failed (some encounter diverged).
        """
        started = time.perf_counter()
        e_count, n = len(self.scenarios), len(self.ids)
        horizon = int(self.n_ticks.max())
        buf = _LogBuffers(horizon // self.log_every + 1, n)
        lyapunov_log = np.full((horizon // self.log_every + 1, e_count), np.nan)
        n_plan = horizon // self.planner_every + 1
        env = self.envelope
        monitor = _MonitorAccumulator(
            n_plan,
            self.goal_m,
            self.goal_dir,
            self.planner_every / self.physics_hz,
            None if env is None else (env.min_speed_mps, env.max_speed_mps),
        )
        tick_v = np.full((n_plan, e_count), np.nan)
        tick_guard = np.zeros((n_plan, e_count), dtype=bool)
        tick_cross = np.zeros((n_plan, e_count), dtype=bool)
        events: list[list[RunEvent]] = [[] for _ in range(e_count)]
        stopped: dict[int, _Stopped] = {}
        model = KinematicModel(n, self.envelope)
        try:
            self._loop(
                model, buf, lyapunov_log, monitor, (tick_v, tick_guard, tick_cross), events, stopped
            )
        except FlightModelFailure as failure:
            raise EnsembleFailure(f"{failure.kind}: {failure.detail}") from failure
        finally:
            model.close()
        wall = (time.perf_counter() - started) / e_count
        arrays = buf.arrays()
        results = []
        for e, scenario in enumerate(self.scenarios):
            s = self.blocks.start[e]
            sl = slice(int(s), int(s + self.blocks.size[e]))
            done = stopped[e]
            c = done.count
            per_agent = {
                k: np.ascontiguousarray(v[:c, sl])
                for k, v in arrays.items()
                if k not in ("t_s", "lyapunov")
            }
            trace = done.trace
            k = len(trace.t_s)
            trace = dataclasses.replace(
                trace,
                lyapunov=tick_v[:k, e].copy(),
                guard_any=tick_guard[:k, e].copy(),
                crossing_any=tick_cross[:k, e].copy(),
            )
            surveillance = make_surveillance(scenario)
            link_stats = surveillance.statistics()
            tlog, details = surveillance_record(surveillance)
            surveillance.close()
            results.append(
                RunResult(
                    scenario=scenario,
                    t_s=arrays["t_s"][:c].copy(),
                    lyapunov=lyapunov_log[:c, e].copy(),
                    **per_agent,
                    guard_activations=done.guard_count,
                    captured_at_s=done.captured_at,
                    events=sorted(done.events, key=lambda ev: ev.t_s),
                    status="ok",
                    reason="",
                    wall_time_s=wall,
                    link_stats=link_stats,
                    tlog=tlog,
                    surveillance_details=details,
                    capture_radius_m=None
                    if self.capture is None
                    else self.capture.radius_m[sl].copy(),
                    model_diagnostics={},
                    planner_trace=dataclasses.asdict(trace),
                )
            )
        return results

    def _loop(
        self,
        model: KinematicModel,
        buf: _LogBuffers,
        lyapunov_log: FloatArray,
        monitor: _MonitorAccumulator,
        ticks: tuple[FloatArray, BoolArray, BoolArray],
        events: list[list[RunEvent]],
        stopped: dict[int, _Stopped],
    ) -> None:
        """The lone loop of :class:`~atm_dnf.run.simulation.Simulation`, per-encounter stops."""
        blocks, ids = self.blocks, self.ids
        tick_v, tick_guard, tick_cross = ticks
        n = len(ids)
        physics_hz, planner_every, log_every = self.physics_hz, self.planner_every, self.log_every
        dt = 1.0 / physics_hz
        stop_flag = np.array([s.simulation.stop_when_all_arrived for s in self.scenarios])
        stop_ticks = set(self.n_ticks.tolist())
        live = np.ones(len(self.scenarios), dtype=bool)
        guard_count = np.zeros(n, dtype=int)
        saturated_since_log = np.zeros(n, dtype=bool)
        guard_since_log = np.zeros(n, dtype=bool)
        phi, v_terms = np.full(n, np.nan), np.full(n, np.nan)
        omega_ff = np.zeros((n, 3))
        captured_at = np.full(n, np.nan)
        commands = Commands.zeros(n)
        state = model.reset(self._initial_state())
        for tick in range(int(self.n_ticks.max()) + 1):
            t = tick / physics_hz
            if tick % planner_every == 0:
                out = self.planner.plan(self._observation(state))
                guard = out.guard_active & state.active
                guard_count += guard
                guard_since_log |= guard
                phi, v_terms = out.phi, out.lyapunov_terms
                u, omega = out.u_mps, out.omega_radps
                took = None
                if self.capture is not None:
                    state, u, omega, took = self._apply_capture(
                        t, state, out, model, captured_at, events
                    )
                omega_ff = _feedforward(out, omega, took, blocks.encounter_of)
                k = monitor.k
                before = monitor.crossings.copy()
                for start, i, duration, gticks in monitor.planner_tick(t, state, u, guard, v_terms):
                    events[blocks.encounter_of[i]].append(
                        _guard_event(start, ids[i], duration, gticks)
                    )
                if k < tick_v.shape[0]:
                    tick_v[k] = blocks.sums(v_terms, state.active)
                    tick_guard[k] = blocks.any(guard)
                    tick_cross[k] = blocks.any(monitor.crossings != before)
                commands = Commands(np.asarray(u, dtype=float), np.asarray(omega, dtype=float))
            if tick % log_every == 0:
                row = tick // log_every
                buf.store(
                    row,
                    t,
                    state,
                    commands,
                    phi,
                    v_terms,
                    saturated_since_log,
                    guard_since_log,
                    omega_ff,
                )
                lyapunov_log[row] = blocks.sums(v_terms, state.active)
                saturated_since_log.fill(False)
                guard_since_log.fill(False)
            ending = live & (self.n_ticks == tick) if tick in stop_ticks else np.zeros_like(live)
            if stop_flag.any():
                left = live & stop_flag & ~ending & ~blocks.any(state.active)
                for e in np.flatnonzero(left):
                    events[e].append(
                        RunEvent(t, "", "all_left", "every aircraft has left the encounter")
                    )
                ending |= left
            for e in np.flatnonzero(ending):
                stopped[int(e)] = self._stop(
                    int(e), buf.count, monitor, guard_count, events[e], captured_at
                )
            live &= ~ending
            if not live.any():
                break
            active_before = state.active
            state = model.step(commands, dt)
            saturated_since_log |= model.last_saturated
            monitor.physics_step(active_before, model.last_saturated)

    def _stop(
        self,
        e: int,
        count: int,
        monitor: _MonitorAccumulator,
        guard_count: np.ndarray,
        events: list[RunEvent],
        captured_at: FloatArray,
    ) -> _Stopped:
        """Encounter ``e``'s accumulators now, as its lone run ends them."""
        s = int(self.blocks.start[e])
        sl = slice(s, s + int(self.blocks.size[e]))
        final = copy.deepcopy(monitor)  # closing the open guard episodes changes it
        events = list(events)  # what its agents do after the stop is not its run's
        for start, i, duration, gticks in final.open_guard_episodes():
            if sl.start <= i < sl.stop:
                events.append(_guard_event(start, self.ids[i], duration, gticks))
        whole = final.trace()
        trace = PlannerTrace(
            t_s=whole.t_s.copy(),
            lyapunov=whole.lyapunov,
            guard_any=whole.guard_any,
            crossing_any=whole.crossing_any,
            active_ticks=whole.active_ticks[sl].copy(),
            guard_ticks=whole.guard_ticks[sl].copy(),
            stale_ticks=whole.stale_ticks[sl].copy(),
            active_steps=whole.active_steps[sl].copy(),
            limited_steps=whole.limited_steps[sl].copy(),
            crossings=whole.crossings[sl].copy(),
            chatter_episodes=whole.chatter_episodes[sl].copy(),
            planner_period_s=whole.planner_period_s,
        )
        return _Stopped(count, trace, guard_count[sl].copy(), events, captured_at[sl].copy())

    def _apply_capture(
        self,
        t: float,
        state: FleetState,
        out: PlanOutput,
        model: KinematicModel,
        captured_at: FloatArray,
        events: list[list[RunEvent]],
    ) -> tuple[FleetState, FloatArray, FloatArray, BoolArray | None]:
        """Flyable policy at planner tick ``t`` [s]: the lone run's capture, per encounter.

        Parameters
        ----------
        captured_at : ndarray, shape (N,)
            Capture times [s], NaN until captured; updated in place.
        events : list of E lists of RunEvent
            Each encounter's events; its ``captured`` events are appended.

        Returns
        -------
        state : FleetState
            With the agents captured under ``"leave"`` inactive.
        u_mps : ndarray, shape (N,); omega_radps : ndarray, shape (N, 3)
            The held commands: the hold-goal law on the captured rows.
        took : ndarray of bool, shape (E,), or None
            The encounters whose lone run took the capture branch (some agent
            captured now or before); None: none did.
        """
        capture = self.capture
        assert capture is not None
        u, omega = out.u_mps, out.omega_radps
        inside = capture.captured(state, self.goal_m, self.goal_attitude_rad)
        if np.isnan(captured_at).all() and not inside.any():  # nobody, now or before
            return state, u, omega, None
        newly = inside & np.isnan(captured_at)
        for i in np.flatnonzero(newly):
            captured_at[i] = t
            events[self.blocks.encounter_of[i]].append(
                RunEvent(
                    t, self.ids[i], "captured", f"within {capture.radius_m[i]:.1f} m of its goal"
                )
            )
        done = ~np.isnan(captured_at)
        hold_u, hold_omega = hold_goal_commands(
            state, self.goal_attitude_rad, self.envelope, capture
        )
        u = np.where(done, hold_u, u)
        omega = np.where(done[:, None], hold_omega, omega)
        if capture.after_capture == "leave" and newly.any():
            # the agents captured before left then: only the new ones change
            active = state.active & ~done
            state = dataclasses.replace(state, active=active)
            model.set_active(active)
        return state, u, omega, self.blocks.any(done)


def _feedforward(
    out: PlanOutput, omega_held: FloatArray, took: BoolArray | None, encounter_of: np.ndarray
) -> FloatArray:
    """Feed-forward part of the held omega (N, 3) [rad/s], row by row as each lone run's.

    An encounter that took the capture branch (``took``) zeroes the rows whose omega
    the capture rule replaced (:func:`~atm_dnf.run.simulation._held_feedforward`);
    the others keep the planner's feed-forward.
    """
    if took is None:
        return _held_feedforward(out, out.omega_radps)
    if out.omega_feedforward_radps is None:
        return np.zeros_like(omega_held)
    replaced = np.any(omega_held != out.omega_radps, axis=1) & took[encounter_of]
    return np.where(replaced[:, None], 0.0, out.omega_feedforward_radps)


def _stacked_envelope(envelopes: Sequence[Envelope | None]) -> Envelope | None:
    """The encounters' envelopes, row after row (N agents); None under the paper policy."""
    if any(env is None for env in envelopes):
        return None
    fields = [f.name for f in dataclasses.fields(Envelope)]
    return Envelope(
        **{name: np.concatenate([getattr(env, name) for env in envelopes]) for name in fields}
    )


def _stacked_capture(rules: Sequence[CaptureRule | None]) -> CaptureRule | None:
    """The encounters' capture rules as one: per-agent radii, the shared scalars.

    The heading tolerance and gains come from the ``[planner]`` table and
    ``after_capture`` from the simulation, all in the ensemble key.
    """
    if any(rule is None for rule in rules):
        return None
    first = rules[0]
    assert first is not None
    return dataclasses.replace(
        first, radius_m=np.concatenate([r.radius_m for r in rules if r is not None])
    )
