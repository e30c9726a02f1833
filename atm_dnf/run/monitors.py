"""Monitors of the theory's assumptions, computed from an in-memory RunResult.

The DNF's guarantees (the paper's Lyapunov argument, eq. (6)) hold only where
its assumptions do: u unbounded (no speed guard, no envelope clamp),
references phi_nh differentiable (no goal-plane crossing, where sgn(p_i) flips
them), neighbour states current, the aircraft inside the workspace. These
monitors say, per run, how much of it the argument covers:

Per agent (columns of ``summary.csv``, :func:`agent_monitors`):

* ``guard_fraction``: planner ticks with the speed guard clipping u / active ticks;
* ``limit_fraction``: physics steps with the held u on a speed bound of the
  envelope (the flyable policy's forward-only clamp) or any envelope limit
  clipping a command / active steps;
* ``stale_track_fraction``: planner ticks with a neighbour track older than one
  planner period or missing (MAVLink; 0 with ideal surveillance);
* ``goal_plane_crossings``, ``chattering_episodes``: sgn(p_i) flips between
  planner ticks, and runs of at least 3 of them each within 10 ticks;
* ``stayed_in_workspace``;
* ``livelock``, ``livelock_start_s``: :func:`livelock_start`.

Per run (``monitors.csv``, :func:`run_monitors`): the fractions of planner
steps with the guard active at either end (``guard_step_fraction``), within
:data:`CROSSING_WINDOW_STEPS` steps of a goal-plane crossing
(``crossing_window_fraction``), either (``excepted_fraction``) and neither
(``lyapunov_covered_fraction``: where the argument applies); the approach (last
guard step to first crossing window) and V after it; V's increasing steps, the
sum of its increases against the sum of its decreases, and its largest increase
and when.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from atm_dnf.state import FloatArray, wrap_angle

if TYPE_CHECKING:
    from atm_dnf.run.simulation import PlannerTrace, RunResult

CROSSING_WINDOW_STEPS = 5
"""Planner steps excepted on each side of a goal-plane crossing (as tests/test_section_v.py)."""
V_TOL = 1e-9
"""An increase of V above this over one planner step counts as increasing."""
LIVELOCK_MIN_LOOPS = 2
"""Full loops without closing on the goal, to the end of the run, that make a livelock."""


def planner_trace(result: RunResult) -> PlannerTrace | None:
    """The run's :class:`~atm_dnf.run.simulation.PlannerTrace` (None if it has none)."""
    from atm_dnf.run.simulation import PlannerTrace

    return None if result.planner_trace is None else PlannerTrace(**result.planner_trace)


def _fraction(count: np.ndarray, total: np.ndarray) -> np.ndarray:
    return np.where(total > 0, count / np.maximum(total, 1), 0.0)


def livelock_start(
    t_s: FloatArray,
    position_m: FloatArray,
    goal_m: FloatArray,
    reached_goal: bool,
    closing_m: float,
) -> float:
    """When an aircraft started circling without closing on its goal; NaN if it did not.

    From the logged track alone: the horizontal track angle of consecutive log
    samples is unwrapped into the turned angle; a loop is a stretch over which
    it turns by a full 2 pi (around a point, the other aircraft or the goal
    alike). A loop *closes* when the goal distance at its end is at least
    ``closing_m`` below the one at its start. An aircraft livelocks when it
    has not reached its goal and the run ends with at least
    :data:`LIVELOCK_MIN_LOOPS` consecutive loops that do not close; the start
    is that of the first of them.

    Parameters
    ----------
    t_s : (T,); position_m : (T, 3) NED [m] while active; goal_m : (3,)
    reached_goal : bool
    closing_m : float
        Progress towards the goal a loop must make to count as closing [m].
    """
    if reached_goal or len(t_s) < 3:
        return math.nan
    step = np.diff(position_m[:, :2], axis=0)
    moving = np.linalg.norm(step, axis=1) > 0.0
    if moving.sum() < 3:
        return math.nan
    heading = np.arctan2(step[moving, 1], step[moving, 0])
    turned = np.concatenate([[0.0], np.cumsum(wrap_angle(np.diff(heading)))])
    sample = np.flatnonzero(moving)  # log sample at the start of each moving segment
    dist = np.linalg.norm(position_m - goal_m[None], axis=1)
    loops: list[tuple[int, bool]] = []  # (start sample, closes)
    s = 0
    while s < len(turned):
        ahead = np.flatnonzero(np.abs(turned[s:] - turned[s]) >= 2.0 * math.pi)
        if len(ahead) == 0:
            break
        e = s + int(ahead[0])
        k0, k1 = int(sample[s]), int(sample[e])
        loops.append((k0, bool(dist[k1] < dist[k0] - closing_m)))
        s = e
    tail = 0
    for _, closes in reversed(loops):
        if closes:
            break
        tail += 1
    if tail < LIVELOCK_MIN_LOOPS:
        return math.nan
    return float(t_s[loops[len(loops) - tail][0]])


def agent_monitors(result: RunResult, reached_goal: np.ndarray) -> pd.DataFrame:
    """Per-agent monitor columns (module docstring), one row per agent in index order.

    Parameters
    ----------
    result : RunResult
    reached_goal : ndarray of bool, shape (N,)
        ``summary.csv``'s ``reached_goal``.
    """
    sc = result.scenario
    n = sc.n_agents
    goal = np.array([a.goal_m for a in sc.agents], dtype=float).reshape(n, 3)
    radius = np.array([a.radius_m for a in sc.agents], dtype=float)
    trace = planner_trace(result)
    out: dict[str, Any] = {"agent": result.agent_ids}
    if trace is not None:
        out["guard_fraction"] = _fraction(trace.guard_ticks, trace.active_ticks)
        out["limit_fraction"] = _fraction(trace.limited_steps, trace.active_steps)
        out["stale_track_fraction"] = _fraction(trace.stale_ticks, trace.active_ticks)
        out["goal_plane_crossings"] = trace.crossings
        out["chattering_episodes"] = trace.chatter_episodes
    if len(result.t_s) == 0:  # a run that failed before its first log sample
        out["stayed_in_workspace"] = [True] * n
        out["livelock"] = [False] * n
        out["livelock_start_s"] = [math.nan] * n
        return pd.DataFrame(out)
    active = np.asarray(result.active, dtype=bool).reshape(len(result.t_s), n)
    inside = np.linalg.norm(result.position_m, axis=2) < sc.world.radius_m
    out["stayed_in_workspace"] = [bool(np.all(inside[active[:, i], i])) for i in range(n)]
    starts = []
    for i in range(n):
        act = active[:, i]
        starts.append(
            livelock_start(
                result.t_s[act],
                result.position_m[act, i],
                goal[i],
                bool(reached_goal[i]),
                radius[i],
            )
        )
    out["livelock"] = [not math.isnan(s) for s in starts]
    out["livelock_start_s"] = starts
    return pd.DataFrame(out)


def _window(mask: np.ndarray, width: int) -> np.ndarray:
    """``mask`` widened by ``width`` samples on each side."""
    out = mask.copy()
    for shift in range(1, width + 1):
        out[shift:] |= mask[:-shift]
        out[:-shift] |= mask[shift:]
    return out


def run_monitors(result: RunResult, agents: pd.DataFrame) -> dict[str, float]:
    """The run-level monitors (one row of ``monitors.csv``; module docstring).

    Steps are the intervals between consecutive planner ticks.
    """
    out: dict[str, float] = {}
    trace = planner_trace(result)
    nan = math.nan
    keys = (
        "planner_steps guard_step_fraction crossing_window_fraction excepted_fraction "
        "lyapunov_covered_fraction approach_start_s approach_end_s approach_fraction "
        "v_start v_at_approach_end v_final v_max_after_approach v_increasing_steps "
        "v_increase_sum v_decrease_sum v_max_increase v_max_increase_t_s "
        "v_increasing_steps_covered v_max_increase_covered"
    ).split()
    out.update(dict.fromkeys(keys, nan))
    if trace is not None and len(trace.t_s) >= 2 and np.isfinite(trace.lyapunov).all():
        t, v = trace.t_s, trace.lyapunov
        dv = np.diff(v)
        guarded = trace.guard_any[1:] | trace.guard_any[:-1]
        near = _window(trace.crossing_any[1:], CROSSING_WINDOW_STEPS)
        clean = ~guarded & ~near
        steps = len(dv)
        out["planner_steps"] = float(steps)
        out["guard_step_fraction"] = float(np.mean(guarded))
        out["crossing_window_fraction"] = float(np.mean(near))
        out["excepted_fraction"] = float(np.mean(~clean))
        out["lyapunov_covered_fraction"] = float(np.mean(clean))
        start = int(np.flatnonzero(guarded)[-1]) + 1 if guarded.any() else 0
        end = int(np.flatnonzero(near)[0]) if near.any() else steps
        if end > start:
            out["approach_start_s"] = float(t[start])
            out["approach_end_s"] = float(t[end])
            out["approach_fraction"] = (end - start) / steps
            out["v_at_approach_end"] = float(v[end])
            out["v_max_after_approach"] = float(np.max(v[end:]))
        rising = dv > V_TOL
        out["v_start"] = float(v[0])
        out["v_final"] = float(v[-1])
        out["v_increasing_steps"] = float(np.sum(rising))
        out["v_increase_sum"] = float(np.sum(dv[dv > 0]))
        out["v_decrease_sum"] = float(-np.sum(dv[dv < 0]))
        k = int(np.argmax(dv))
        out["v_max_increase"] = float(dv[k])
        out["v_max_increase_t_s"] = float(t[k + 1])
        out["v_increasing_steps_covered"] = float(np.sum(rising & clean))
        out["v_max_increase_covered"] = float(np.max(dv[clean])) if clean.any() else nan
    for col in ("guard_fraction", "limit_fraction", "stale_track_fraction"):
        out[f"max_{col}"] = float(agents[col].max()) if col in agents and len(agents) else nan
    for col in ("goal_plane_crossings", "chattering_episodes"):
        out[col] = float(agents[col].sum()) if col in agents else nan
    out["agents_left_workspace"] = float((~agents["stayed_in_workspace"].astype(bool)).sum())
    out["livelocked_agents"] = float(agents["livelock"].sum())
    starts = agents["livelock_start_s"].to_numpy(dtype=float)
    out["first_livelock_s"] = float(np.nanmin(starts)) if np.isfinite(starts).any() else nan
    return out


def monitor_events(agents: pd.DataFrame) -> list[tuple[float, str, str, str]]:
    """``livelock`` events (start of the circling, per agent) for ``events.csv``."""
    events = []
    for _, row in agents.iterrows():
        if bool(row["livelock"]):
            events.append(
                (
                    float(row["livelock_start_s"]),
                    str(row["agent"]),
                    "livelock",
                    f"circling without closing on its goal, {LIVELOCK_MIN_LOOPS}+ loops to the end",
                )
            )
    return events


def reached_goal(result: RunResult) -> np.ndarray:
    """``summary.csv``'s ``reached_goal`` of every agent, shape (N,) bool."""
    from atm_dnf.run.summary import arrival_tolerances, first_of_final_run

    sc = result.scenario
    n = sc.n_agents
    if len(result.t_s) == 0:
        return np.zeros(n, dtype=bool)
    tol = arrival_tolerances(sc, result.capture_radius_m)
    goal = np.array([a.goal_m for a in sc.agents], dtype=float).reshape(n, 3)
    near = np.linalg.norm(result.position_m - goal[None], axis=2) <= tol.radius_m[None, :]
    captured = ~np.isnan(result.captured_at_s)
    return captured | np.array([first_of_final_run(near[:, i]) >= 0 for i in range(n)])


def with_monitor_columns(summary: pd.DataFrame, result: RunResult) -> pd.DataFrame:
    """``summary.csv`` with the per-agent monitor columns appended."""
    agents = agent_monitors(result, reached_goal(result))
    return summary.merge(agents, on="agent", how="left", sort=False)


def monitors_frame(result: RunResult) -> pd.DataFrame:
    """``monitors.csv``: one row of run-level monitors."""
    agents = agent_monitors(result, reached_goal(result))
    return pd.DataFrame([run_monitors(result, agents)])


def write_monitors(result: RunResult, out_dir: Any) -> None:
    """Write ``monitors.csv`` into a run folder."""
    from pathlib import Path

    monitors_frame(result).to_csv(Path(out_dir) / "monitors.csv", index=False)


def livelock_events(result: RunResult) -> list[tuple[float, str, str, str]]:
    """The ``livelock`` events of a run (:func:`monitor_events`)."""
    return monitor_events(agent_monitors(result, reached_goal(result)))
