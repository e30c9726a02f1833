"""Planner and kinematic-simulation benchmarks (figures quoted in README.md).

1. Wall time of the seed scenario (Section V, 20 s at 1 kHz).
2. Simulated steps per second for N = 4, 16, 64, 256 agents (product form,
   planner at every physics step), to show the growth with N.
3. The vectorised planner against a per-agent Python loop over the same
   Observation (``planner.plan(obs.select(i))`` for each i), same run, N = 64.
4. One ``plan()`` call for N = 4 (each agent sees 3 neighbours), the per-tick
   cost that matters for the 6-DOF runs, against the same loop and against the
   figure measured before the planner was slimmed down (``PLAN_N4_BEFORE_US``).

Run: ``.venv/bin/python benchmarks/bench_planner.py [--quick]``. Numbers are
medians of repeats; the ratios are what the README quotes.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from atm_dnf.paths import scenarios_dir
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import build_observations
from atm_dnf.run.simulation import Simulation, initial_fleet_state
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.surveillance.tracks import TrackTable
from benchmarks.scenes import sphere_swap

# [us] one plan() call, N = 4, with vectorised_vs_loop below at commit 7b2ebc4 (before
# potential_terms), on the machine of that change, timed alternately with the new code
# (medians 460-530 us against 295-345 us after). Machine-dependent: a reference only.
PLAN_N4_BEFORE_US = 500.0


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def seed_wall_time() -> float:
    scenario = load_scenario(scenarios_dir() / "seed_4agents.toml")
    start = time.perf_counter()
    Simulation(scenario).run()
    return time.perf_counter() - start


def steps_per_second(n_agents: int, ticks: int) -> float:
    scenario = sphere_swap(n_agents, duration_s=ticks / 1000.0)
    sim = Simulation(scenario)
    start = time.perf_counter()
    sim.run()
    return (ticks + 1) / (time.perf_counter() - start)


def vectorised_vs_loop(n_agents: int, repeats: int) -> tuple[float, float]:
    scenario = sphere_swap(n_agents)
    state = initial_fleet_state(scenario, None)
    radius = np.array([a.radius_m for a in scenario.agents])
    goal = np.array([a.goal_m for a in scenario.agents])
    goal_att = np.array([a.goal_attitude_rad for a in scenario.agents])
    obs = build_observations(state, radius, goal, goal_att, TrackTable.from_truth(state, radius))
    planner = DNFPlanner.from_scenario(scenario)
    vec = median_time(lambda: planner.plan(obs), repeats)
    loop = median_time(lambda: [planner.plan(obs.select(i)) for i in range(n_agents)], repeats)
    return vec, loop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (CI smoke run)")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7

    print("| measurement | value |")
    print("|---|---|")
    if not args.quick:
        print(f"| seed_4agents, 20 s simulated at 1 kHz: wall time | {seed_wall_time():.1f} s |")
    base = None
    for n in (4, 16, 64, 256):
        ticks = 200 if n <= 64 else 50
        sps = steps_per_second(n, ticks)
        base = base or sps
        print(
            f"| N = {n}: simulated steps per second (planner every step) | {sps:,.0f} "
            f"({sps / base:.2f} x N=4) |"
        )
    vec4, loop4 = vectorised_vs_loop(4, 200 if args.quick else 2000)
    print(
        f"| plan() per call, N=4 | {vec4 * 1e6:.0f} us (was {PLAN_N4_BEFORE_US:.0f} us: "
        f"{PLAN_N4_BEFORE_US / (vec4 * 1e6):.1f} x; per-agent loop {loop4 * 1e6:.0f} us, "
        f"{loop4 / vec4:.1f} x) |"
    )
    vec, loop = vectorised_vs_loop(64, repeats)
    print(f"| N = 64: one planner tick, vectorised | {vec * 1e3:.2f} ms |")
    print(f"| N = 64: one planner tick, per-agent loop | {loop * 1e3:.2f} ms |")
    print(f"| N = 64: speed-up of vectorised over loop (target >= 20) | {loop / vec:.1f} x |")


if __name__ == "__main__":
    main()
