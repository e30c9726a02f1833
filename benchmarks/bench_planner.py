"""Planner benchmarks (figures quoted in README.md), CPU time, ratios from one run.

0. The seed scenario (Section V, 20 s simulated at 1 kHz, planner every step): CPU time.
1. ``plan()`` per call, compiled kernels against the numpy oracle
   (:class:`~atm_dnf.planners.dnf.oracle.OracleDNFPlanner`) on the same
   Observation, N = 4, 16, 64, 256, 1,000 (sphere of agents swapping to the
   antipodes, product form, every agent sees every other).
2. Compile cost of the kernels: the first planner construction and ``plan()``
   in a fresh interpreter with an empty numba cache (as on a fresh clone), and
   again with the cache that run left (the second ``make demo``).
3. Kinematic scaling at constant traffic density with a sensing radius
   (:func:`benchmarks.scenes.constant_density_sphere`: c172p on a sphere
   whose area grows with N, flyable policy, 3 km sensing radius, 10 Hz physics
   and planner, 2 s): CPU time per simulation step and peak memory (each N in
   its own process, ``resource.getrusage``), at N = 1,000 and 10,000, and the
   growth exponent of the per-step cost; then the run folder write
   (``write_run_folder``), to show what a whole run costs after the simulation,
   with the peak memory of the simulation alone and of the whole run.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--quick] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from atm_dnf.planners.dnf.oracle import OracleDNFPlanner
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.planners.observation import Observation, ObservationBuilder
from atm_dnf.run.simulation import initial_fleet_state
from atm_dnf.scenario.model import Scenario
from benchmarks.scenes import sphere_swap

ROOT = Path(__file__).resolve().parent.parent
PLAN_SIZES = (4, 16, 64, 256, 1000)
SCALING_SIZES = (1000, 10000)


def cpu_per_call(fn, budget_s: float, repeats: int) -> float:
    """Median CPU time of one call [s], over ``repeats`` batches of about ``budget_s``."""
    start = time.process_time()
    fn()
    once = max(time.process_time() - start, 1e-7)
    number = max(1, int(budget_s / once))
    samples = []
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(number):
            fn()
        samples.append((time.process_time() - start) / number)
    return statistics.median(samples)


def observation(scenario: Scenario, planner: DNFPlanner) -> Observation:
    """The observations of the scenario's start (ideal surveillance)."""
    state = initial_fleet_state(scenario, None)
    radius = np.array([a.radius_m for a in scenario.agents])
    goal = np.array([a.goal_m for a in scenario.agents])
    goal_att = np.array([a.goal_attitude_rad for a in scenario.agents])
    builder = ObservationBuilder(radius, goal, goal_att, None, planner.neighbour_radius_m)
    return builder.from_truth(state, state, radius)


def seed_run_cpu_s() -> float:
    """CPU time of the seed scenario (Section V, 20 s at 1 kHz, planner every step) [s]."""
    from atm_dnf.paths import scenarios_dir
    from atm_dnf.run.simulation import Simulation
    from atm_dnf.scenario.loader import load_scenario

    sim = Simulation(load_scenario(scenarios_dir() / "seed_4agents.toml"))
    start = time.process_time()
    sim.run()
    return time.process_time() - start


def plan_table(quick: bool) -> dict[str, dict[str, float]]:
    """Compiled and oracle ``plan()`` per call [us] for each N."""
    table = {}
    for n in PLAN_SIZES:
        scenario = sphere_swap(n)
        planner = DNFPlanner.from_scenario(scenario)
        obs = observation(scenario, planner)
        oracle = OracleDNFPlanner(planner)
        budget = 0.05 if quick else 0.3
        repeats = 3 if quick else 7
        compiled = cpu_per_call(lambda p=planner, o=obs: p.plan(o), budget, repeats)
        numpy_s = cpu_per_call(
            lambda p=oracle, o=obs: p.plan(o), budget, 3 if n >= 256 else repeats
        )
        table[str(n)] = {
            "compiled_us": compiled * 1e6,
            "oracle_us": numpy_s * 1e6,
            "speedup": numpy_s / compiled,
        }
    return table


_COMPILE_CHILD = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from atm_dnf.paths import scenarios_dir
from atm_dnf.planners.dnf.planner import DNFPlanner
from atm_dnf.scenario.loader import load_scenario
from benchmarks.bench_planner import observation
scenario = load_scenario(scenarios_dir() / "seed_4agents.toml")
clocks = (time.perf_counter, time.process_time)
marks = [[clock() for clock in clocks]]
planner = DNFPlanner.from_scenario(scenario)  # the first jitted call: relation tables
obs = observation(scenario, planner)
planner.plan(obs)  # compiles or loads the control kernel
marks.append([clock() for clock in clocks])
planner.plan(obs)
marks.append([clock() for clock in clocks])
wall, cpu = ((marks[1][c] - marks[0][c]) - (marks[2][c] - marks[1][c]) for c in range(2))
print(json.dumps({"wall": wall, "cpu": cpu}))
"""


def compile_cost() -> dict[str, float]:
    """Kernel compile (fresh cache) and cache load (warm cache) [s], one process each.

    Everything the seed scenario's planner jit-compiles, from the first call to the
    first ``plan()`` (less one ``plan()``); wall and CPU time.
    """
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = {}
        for name in ("compile_fresh_cache", "compile_warm_cache"):
            done = subprocess.run(
                [sys.executable, "-c", _COMPILE_CHILD, str(ROOT)],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            times = json.loads(done.stdout.strip())
            out[f"{name}_s"] = times["wall"]
            out[f"{name}_cpu_s"] = times["cpu"]
    return out


def peak_rss_mib() -> float:
    """This process's peak resident memory [MiB]: ``VmHWM`` of ``/proc/self/status`` on Linux
    (its own, from its exec), else ``getrusage``'s ``ru_maxrss``, which Linux carries over
    from the parent at the fork and so only bounds it from above."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def scaling_child(n: int, write_folder: bool) -> dict[str, float]:
    """One scaling measurement in this process (run by :func:`scaling` in a subprocess)."""
    from atm_dnf.run.folder import write_run_folder
    from atm_dnf.run.simulation import Simulation
    from benchmarks.scenes import constant_density_sphere

    Simulation(constant_density_sphere(20, duration_s=0.2)).run()  # load the kernels
    scenario = constant_density_sphere(n)
    planner = DNFPlanner.from_scenario(scenario)
    obs = observation(scenario, planner)
    sim = Simulation(scenario)
    start = time.process_time()
    result = sim.run()
    simulate_s = time.process_time() - start
    ticks = len(result.t_s)
    out = {
        "n_agents": n,
        "steps": ticks,
        "step_ms": simulate_s / ticks * 1e3,
        "simulate_s": simulate_s,
        "neighbours_per_agent": obs.n_entries / n,
        "plan_ms": cpu_per_call(lambda: planner.plan(obs), 0.2, 3) * 1e3,
        "status": result.status,
    }
    out["peak_rss_simulation_mib"] = peak_rss_mib()
    if write_folder:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.process_time()
            write_run_folder(result, Path(tmp) / "run")
            out["write_folder_s"] = time.process_time() - start
    out["peak_rss_mib"] = peak_rss_mib()
    return out


def scaling() -> dict[str, object]:
    """Per-step cost and peak memory at each N of SCALING_SIZES, each in a fresh process."""
    rows = {}
    for n in SCALING_SIZES:
        done = subprocess.run(
            [sys.executable, __file__, "--scaling-child", str(n)],
            capture_output=True,
            text=True,
            check=True,
        )
        rows[str(n)] = json.loads(done.stdout.strip().splitlines()[-1])
    small, large = (rows[str(n)] for n in SCALING_SIZES)
    growth = math.log(large["step_ms"] / small["step_ms"]) / math.log(
        SCALING_SIZES[1] / SCALING_SIZES[0]
    )
    return {"runs": rows, "step_cost_exponent": growth}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (CI smoke run)")
    parser.add_argument("--json", type=Path, help="write the figures here")
    parser.add_argument("--scaling-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.scaling_child:
        n = args.scaling_child
        print(json.dumps(scaling_child(n, write_folder=True)))
        return

    figures: dict[str, object] = {}
    table = plan_table(args.quick)
    figures["plan"] = table
    n4 = table["4"]
    figures["plan_n4_us"] = n4["compiled_us"]
    figures["plan_n4_oracle_us"] = n4["oracle_us"]
    figures["plan_n4_speedup"] = n4["speedup"]
    print("| N | compiled plan() | numpy oracle | speed-up |")
    print("|---:|---:|---:|---:|")
    for n, row in table.items():
        print(
            f"| {n} | {row['compiled_us']:,.1f} us | {row['oracle_us']:,.0f} us "
            f"| {row['speedup']:.1f} x |"
        )
    figures["seed_run_cpu_s"] = seed_run_cpu_s()
    print(f"seed_4agents, 20 s at 1 kHz: {figures['seed_run_cpu_s']:.2f} s CPU")
    figures.update(compile_cost())
    print(
        f"compile: fresh cache {figures['compile_fresh_cache_s']:.2f} s "
        f"(CPU {figures['compile_fresh_cache_cpu_s']:.2f} s), warm cache "
        f"{figures['compile_warm_cache_s']:.2f} s (CPU {figures['compile_warm_cache_cpu_s']:.2f} s)"
    )
    scale = scaling()
    figures["scaling"] = scale
    for n, row in scale["runs"].items():  # type: ignore[union-attr]
        extra = ""
        if "write_folder_s" in row:
            extra = (
                f", simulate {row['simulate_s']:.2f} s, write folder {row['write_folder_s']:.2f} s"
            )
        print(
            f"N = {n}: {row['step_ms']:.1f} ms per step (plan {row['plan_ms']:.1f} ms, "
            f"{row['neighbours_per_agent']:.1f} neighbours each), "
            f"peak {row['peak_rss_simulation_mib']:.0f} MiB simulating, "
            f"{row['peak_rss_mib']:.0f} MiB with the folder{extra}"
        )
    print(f"per-step cost growth 1,000 -> 10,000: N^{scale['step_cost_exponent']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
