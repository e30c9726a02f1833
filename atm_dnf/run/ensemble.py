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

What packs (:func:`ensemble_key`): kinematic model, ``paper`` speed policy, ideal
surveillance, the same physics / planner / log rates, world radius and
``[planner]`` table (the kernels take these as scalars), and a planner that
lists every neighbour (no sensing radius, so no k-d tree search whose pairs
would span encounters) or none (a neighbour radius of 0: "none" ignores
traffic, so its lists are left empty). Anything else (6-DOF, MAVLink, ``flyable``) flies alone.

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
from atm_dnf.run.factory import agent_radii, make_planner, make_surveillance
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
from atm_dnf.state import BoolArray, Commands, FleetState, FloatArray, forward_unit_vector


class EnsembleFailure(RuntimeError):
    """A flight-model failure inside an ensemble: fly its encounters one by one."""


def ensemble_key(scenario: Scenario) -> Hashable | None:
    """What a scenario must share with others to fly in one ensemble; None: it flies alone.

    Two scenarios with equal keys pack (module docstring). The key holds the
    rates, the world radius and the ``[planner]`` table; the model, policy and
    surveillance are fixed by the conditions, and a sensing radius flies alone. It
    is read from the settings only (no planner is built: the batch's parent process
    never loads the compiled kernels); :class:`EnsembleSimulation` checks the
    planner's neighbour radius itself and refuses one it cannot honour.
    """
    sim = scenario.simulation
    if (
        sim.model != "kinematic"
        or sim.speed_policy != "paper"
        or scenario.surveillance.kind != "ideal"
        or scenario.surveillance.intruders
    ):
        return None
    if scenario.planner.sensing_radius_m is not None:  # neighbours within a radius
        return None
    return (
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

    def _initial_state(self) -> FleetState:
        parts = [initial_fleet_state(s, None) for s in self.scenarios]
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
            min_speed_mps=nan,
            max_speed_mps=nan,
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
        monitor = _MonitorAccumulator(
            n_plan, self.goal_m, self.goal_dir, self.planner_every / self.physics_hz, None
        )
        tick_v = np.full((n_plan, e_count), np.nan)
        tick_guard = np.zeros((n_plan, e_count), dtype=bool)
        tick_cross = np.zeros((n_plan, e_count), dtype=bool)
        events: list[list[RunEvent]] = [[] for _ in range(e_count)]
        stopped: dict[int, _Stopped] = {}
        model = KinematicModel(n, None)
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
                    captured_at_s=np.full(int(self.blocks.size[e]), np.nan),
                    events=sorted(done.events, key=lambda ev: ev.t_s),
                    status="ok",
                    reason="",
                    wall_time_s=wall,
                    link_stats=link_stats,
                    tlog=tlog,
                    surveillance_details=details,
                    capture_radius_m=None,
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
                omega_ff = _held_feedforward(out, out.omega_radps)
                k = monitor.k
                before = monitor.crossings.copy()
                for start, i, duration, gticks in monitor.planner_tick(
                    t, state, out.u_mps, guard, v_terms
                ):
                    events[blocks.encounter_of[i]].append(
                        _guard_event(start, ids[i], duration, gticks)
                    )
                if k < tick_v.shape[0]:
                    tick_v[k] = blocks.sums(v_terms, state.active)
                    tick_guard[k] = blocks.any(guard)
                    tick_cross[k] = blocks.any(monitor.crossings != before)
                commands = _commands(out)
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
                stopped[int(e)] = self._stop(int(e), buf.count, monitor, guard_count, events[e])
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
        return _Stopped(count, trace, guard_count[sl].copy(), events)


def _commands(out: PlanOutput) -> Commands:
    """The held commands of a planner tick (the paper policy has no capture)."""
    return Commands(np.asarray(out.u_mps, dtype=float), np.asarray(out.omega_radps, dtype=float))
