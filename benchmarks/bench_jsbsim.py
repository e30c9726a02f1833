"""6-DOF benchmark: the coupled run against bare JSBSim stepping (figures quoted in README.md).

For N c172p aircraft on a ring of radius 4 km, each flying to the opposite side
(an N-way conflict at the centre; JSBSim at 120 Hz, autopilot 30 Hz, planner
10 Hz, log 10 Hz, ideal surveillance, flyable policy):

- **bare**: the same N aircraft, trimmed the same way, stepped in lock-step with
  ``FGFDMExec.run()`` for the same simulated time and nothing else;
- **coupled**: ``Simulation(scenario).run()``: planner + autopilot + JSBSim +
  surveillance + logging, everything the run does except writing files, with
  the autopilot as a JSBSim system (the default) and with the Python autopilot
  (``autopilot_backend = "python"``: the laws of ``autopilot/`` compiled for the
  whole fleet, ``atm_dnf/dynamics/autopilot_kernels.py``).

Bare is also measured flying each aircraft's frames of a tick in a row, as the model
flies the system autopilots (``coupled_over_bare_by_aircraft``). Both include the
trims, and each size is warmed up once (not measured). Printed: CPU times, the ratio
coupled / bare, the real-time factors (simulated seconds per CPU second) and where the coupled
run's time goes: the planner, the flight model's ``step`` split into the JSBSim
frames (``FGFDMExec.run()`` with the autopilot in them: the backend's ``fly``)
and the model's wrapper around them (checks, clip, targets, reading the FDMs,
failure checks, the FleetState, plus ``diagnostics()`` at the log ticks), and
the rest of the loop (surveillance, observations, capture, logging). Bare and
coupled alternate and each figure is the median of the repeats, because other
processes on the machine change absolute timings by tens of percent. All times
are CPU time of this process.

The same split is printed for the Python autopilot, whose ``fly`` holds the JSBSim
frames and the autopilot's reads between frames, compiled laws and writes. The two
backends alternate which runs first in each repeat.

Then the JSBSim frames alone (:func:`autopilot_frames`): what the autopilot system
costs per frame, with warm and with disturbed caches. The JSON holds every figure under
the names of the rows, the frames split under ``autopilot_frames`` and the load average.
Stable names per row: ``coupled_over_bare`` (the JSBSim-system autopilot, the default
backend) and ``python_autopilot_over_bare`` (the Python backend), each also
``..._per_repeat`` and ``..._by_aircraft``; ``bare_s``, ``coupled_s``,
``coupled_python_autopilot_s``; the default backend's split ``planner_s``,
``flight_model_s``, ``jsbsim_frames_s``, ``model_wrapper_s``, ``load_and_trim_s`` and the
Python backend's ``python_autopilot_planner_s``, ``python_autopilot_flight_model_s``,
``python_autopilot_fly_s``, ``python_autopilot_wrapper_s``,
``python_autopilot_load_and_trim_s``; the ratios of the minima over the repeats (the least
disturbed runs) ``coupled_over_bare_of_minima`` and ``python_autopilot_over_bare_of_minima``;
every repeat's times ``bare_s_per_repeat``, ``coupled_s_per_repeat``,
``coupled_python_autopilot_s_per_repeat``.

Run: ``.venv/bin/python benchmarks/bench_jsbsim.py [--quick] [--sizes 1 4 16]
[--physics-hz 10] [--repeats 5] [--no-frames] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


import numpy as np

from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.run.factory import make_envelope, make_planner
from atm_dnf.run.simulation import Simulation, initial_fleet_state
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)
from atm_dnf.state import Commands


def ring_scenario(
    n: int, duration_s: float, autopilot_hz: int = 30, planner_hz: int = 10, physics_hz: int = 120
) -> Scenario:
    """N c172p on a 4 km ring, each flying to the opposite side, slightly staggered in height."""
    agents = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        z = 30.0 * ((i % 3) - 1)
        start = (-4000.0 * math.cos(a), -4000.0 * math.sin(a), z)
        goal = (4000.0 * math.cos(a), 4000.0 * math.sin(a), z)
        agents.append(
            AgentSpec(f"A{i + 1}", 150.0, start, (0.0, 0.0, a), goal, (0.0, a), "c172p", 50.0)
        )
    sim = SimulationSettings(
        model="jsbsim",
        speed_policy="flyable",
        duration_s=duration_s,
        physics_hz=physics_hz,
        planner_hz=planner_hz,
        log_hz=10,
        autopilot_hz=autopilot_hz,
    )
    return Scenario(
        f"ring_{n}_c172p",
        World(6000.0, 37.62, -122.38, 1500.0),
        sim,
        PlannerParams(k=4.0),
        SurveillanceSettings(),
        tuple(agents),
    )


def bare_run(scenario: Scenario, by_aircraft: bool = False) -> float:
    """Trim the scenario's aircraft and step only the FDMs; CPU time [s].

    The aircraft are loaded as JSBSim ships them (the Python-autopilot backend
    installs no autopilot system) and nothing but ``run()`` is called: frame by
    frame across the fleet (the reference), or with ``by_aircraft`` each
    aircraft's frames of one simulation tick in a row, as the model flies the
    system autopilots.
    """
    start = time.process_time()
    model = JSBSimModel.from_scenario(scenario, make_envelope(scenario), autopilot_backend="python")
    model.reset(initial_fleet_state(scenario, make_envelope(scenario)))
    runs = [ac.run for ac in model.aircraft]
    if by_aircraft:
        per_tick = 120 // scenario.simulation.physics_hz
        for _ in range(round(scenario.simulation.duration_s * scenario.simulation.physics_hz)):
            for run in runs:
                for _ in range(per_tick):
                    run()
    else:
        for _ in range(round(scenario.simulation.duration_s * 120)):
            for run in runs:
                run()
    return time.process_time() - start


def autopilot_frames(n: int, ticks: int = 40, repeats: int = 15) -> dict[str, float]:
    """CPU time per JSBSim frame [us] of N trimmed c172p in steady flight, JSBSim frames only.

    The fleets live side by side and are stepped in turn, ``repeats`` times
    ``ticks`` batches of 12 frames (a 10 Hz tick) each; each figure is the
    minimum over the repeats (the least disturbed by other processes).
    ``bare`` (no autopilot system) steps frame by frame across the fleet, as
    :func:`bare_run` does; ``bare_by_aircraft`` flies each aircraft's 12 frames
    in a row, as the model flies the system autopilots (``SystemAutopilots.fly``),
    and so do ``scheduler_only`` (the system installed, its update never due),
    ``autopilot_30hz`` (the system as the coupled run flies it) and
    ``autopilot_120hz`` (an update every frame). ``bare_disturbed`` and
    ``autopilot_30hz_disturbed`` are ``bare`` and ``autopilot_30hz`` with 1.3 MB of
    numpy arrays read between two batches (outside the timed part), as the loop's
    Python work does, so the frames start with caches that no longer hold the FDMs.
    """
    scenario = ring_scenario(n, 60.0)
    envelope = make_envelope(scenario)
    commands = Commands(np.full(n, 50.0), np.zeros((n, 3)))
    junk = [np.random.default_rng(i).random((64, 64)) for i in range(40)]
    fleets = {}
    for name, backend, frames_per_update in (
        ("bare", "python", None),
        ("bare_by_aircraft", "python", None),
        ("scheduler_only", "jsbsim", 1e9),
        ("autopilot_30hz", "jsbsim", None),
        ("autopilot_120hz", "jsbsim", 1),
        ("bare_disturbed", "python", None),
        ("autopilot_30hz_disturbed", "jsbsim", None),
    ):
        model = JSBSimModel.from_scenario(scenario, envelope, autopilot_backend=backend)
        model.reset(initial_fleet_state(scenario, envelope))
        model.step(commands, 0.1)  # engaged and flying the command
        if frames_per_update is not None:
            for ac in model.aircraft:
                ac.fdm["atm-ap/frames-per-update"] = frames_per_update
        fleets[name] = [ac.run for ac in model.aircraft]
    best = dict.fromkeys(fleets, math.inf)
    for _ in range(repeats):
        for name, runs in fleets.items():
            disturbed = name.endswith("_disturbed")
            by_frame = name.startswith("bare") and name != "bare_by_aircraft"
            total = 0.0
            for _ in range(ticks):
                if disturbed:
                    for array in junk:
                        array.sum()
                start = time.process_time()
                if by_frame:
                    for _ in range(12):
                        for run in runs:
                            run()
                else:
                    for run in runs:
                        for _ in range(12):
                            run()
                total += time.process_time() - start
            best[name] = min(best[name], total)
    return {f"{name}_us_per_frame": t / (12 * ticks) / n * 1e6 for name, t in best.items()}


class _Timed:
    """Wraps a callable and accumulates its wall time."""

    def __init__(self, fn):  # type: ignore[no-untyped-def]
        self.fn = fn
        self.seconds = 0.0

    def __call__(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        start = time.process_time()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.process_time() - start


class _PlannerProxy:
    """A Planner whose ``plan`` is a timed callable (the wrapped planner's neighbour radius)."""

    def __init__(self, plan: _Timed, neighbour_radius_m: float | None) -> None:
        self.plan = plan
        self.neighbour_radius_m = neighbour_radius_m


class CoupledTimes(NamedTuple):
    """CPU times of one coupled run [s] and its status.

    ``frames`` is the backend's ``fly``: the JSBSim frames with the autopilot in them
    (for the Python backend also its reads between frames, compiled laws and writes).
    """

    total: float
    planner: float
    step: float
    frames: float
    diagnostics: float
    load_and_trim: float
    status: str


def coupled_run(scenario: Scenario, backend: str = "jsbsim") -> CoupledTimes:
    """Full Simulation with the autopilot ``backend``; its CPU times."""
    start = time.process_time()
    planner = make_planner(scenario)
    plan = _Timed(planner.plan)
    model = JSBSimModel.from_scenario(scenario, make_envelope(scenario), autopilot_backend=backend)
    proxy = _PlannerProxy(plan, planner.neighbour_radius_m)
    sim = Simulation(scenario, planner=proxy, flight_model=model)
    step = _Timed(model.step)
    model.step = step  # type: ignore[method-assign]
    frames = _Timed(model.backend.fly)
    model.backend.fly = frames  # type: ignore[method-assign]
    diagnostics = _Timed(model.diagnostics)
    model.diagnostics = diagnostics  # type: ignore[method-assign]
    load_and_trim = _Timed(model._reset)
    model._reset = load_and_trim  # type: ignore[method-assign]
    result = sim.run()
    return CoupledTimes(
        time.process_time() - start,
        plan.seconds,
        step.seconds,
        frames.seconds,
        diagnostics.seconds,
        load_and_trim.seconds,
        result.status,
    )


def split_of(times: list[CoupledTimes]) -> dict[str, float]:
    """Medians over the repeats: total, planner, flight model (step + diagnostics), the
    backend's ``fly`` (frames), the wrapper (flight model - frames), load + trim [s]."""
    med = statistics.median
    return {
        "total": med(t.total for t in times),
        "planner": med(t.planner for t in times),
        "flight_model": med(t.step + t.diagnostics for t in times),
        "frames": med(t.frames for t in times),
        "wrapper": med(t.step - t.frames + t.diagnostics for t in times),
        "load_and_trim": med(t.load_and_trim for t in times),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, one repeat")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--duration-s", type=float, default=None)
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    parser.add_argument(
        "--physics-hz",
        type=int,
        nargs="+",
        default=[120, 10],
        help="simulation tick rates to measure (JSBSim integrates at 120 Hz inside either way)",
    )
    parser.add_argument(
        "--no-frames", action="store_true", help="skip the frames-only autopilot split"
    )
    args = parser.parse_args(argv)
    duration = args.duration_s or (20.0 if args.quick else 60.0)
    repeats = args.repeats or (1 if args.quick else 3)
    load_before = os.getloadavg()
    rows = []
    for physics_hz in args.physics_hz:
        for n in args.sizes:
            scenario = ring_scenario(n, duration, physics_hz=physics_hz)
            # Warm-up (not measured): loads the compiled kernels' caches and the models.
            warm = ring_scenario(n, 1.0, physics_hz=physics_hz)
            bare_run(warm)
            coupled_run(warm)
            coupled_run(warm, "python")
            bare: list[float] = []
            bare_by_aircraft: list[float] = []
            runs: dict[str, list[CoupledTimes]] = {"jsbsim": [], "python": []}
            for k in range(repeats):
                bare.append(bare_run(scenario))
                bare_by_aircraft.append(bare_run(scenario, by_aircraft=True))
                # alternate which backend runs first after the bare runs
                for backend in ("jsbsim", "python") if k % 2 == 0 else ("python", "jsbsim"):
                    runs[backend].append(coupled_run(scenario, backend))
            ratio = [t.total / b for t, b in zip(runs["jsbsim"], bare, strict=True)]
            ratio_py = [t.total / b for t, b in zip(runs["python"], bare, strict=True)]
            b = statistics.median(bare)
            b_ac = statistics.median(bare_by_aircraft)
            split = {name: split_of(times) for name, times in runs.items()}
            c, c_py = split["jsbsim"]["total"], split["python"]["total"]
            status = runs["jsbsim"][-1].status
            status_py = runs["python"][-1].status
            rows.append(
                {
                    "physics_hz": physics_hz,
                    "aircraft": n,
                    "bare_s": b,
                    "bare_by_aircraft_s": b_ac,
                    "coupled_over_bare_by_aircraft": c / b_ac,
                    "coupled_s": c,
                    "coupled_python_autopilot_s": c_py,
                    "coupled_over_bare": c / b,
                    "python_autopilot_over_bare": c_py / b,
                    "python_autopilot_over_bare_by_aircraft": c_py / b_ac,
                    "planner_s": split["jsbsim"]["planner"],
                    "flight_model_s": split["jsbsim"]["flight_model"],
                    "jsbsim_frames_s": split["jsbsim"]["frames"],
                    "model_wrapper_s": split["jsbsim"]["wrapper"],
                    "load_and_trim_s": split["jsbsim"]["load_and_trim"],
                    "coupled_over_bare_per_repeat": ratio,
                    "python_autopilot_planner_s": split["python"]["planner"],
                    "python_autopilot_flight_model_s": split["python"]["flight_model"],
                    "python_autopilot_fly_s": split["python"]["frames"],
                    "python_autopilot_wrapper_s": split["python"]["wrapper"],
                    "python_autopilot_load_and_trim_s": split["python"]["load_and_trim"],
                    "python_autopilot_over_bare_per_repeat": ratio_py,
                    # the least disturbed runs: minima over the repeats
                    "coupled_over_bare_of_minima": min(t.total for t in runs["jsbsim"]) / min(bare),
                    "python_autopilot_over_bare_of_minima": min(t.total for t in runs["python"])
                    / min(bare),
                    "bare_s_per_repeat": bare,
                    "coupled_s_per_repeat": [t.total for t in runs["jsbsim"]],
                    "coupled_python_autopilot_s_per_repeat": [t.total for t in runs["python"]],
                    "status": status,
                    "python_autopilot_status": status_py,
                }
            )
            print(
                f"physics {physics_hz} Hz, N={n}: bare {b:.2f} s "
                f"(aircraft by aircraft {b_ac:.2f} s), "
                f"coupled {c:.2f} s ({c / b:.2f}x; {c / b_ac:.2f}x), "
                f"with the Python autopilot {c_py:.2f} s ({c_py / b:.2f}x); ratios of the "
                f"minima {rows[-1]['coupled_over_bare_of_minima']:.2f}x and "
                f"{rows[-1]['python_autopilot_over_bare_of_minima']:.2f}x",
                file=sys.stderr,
                flush=True,
            )
    print(
        f"\nc172p ring, JSBSim 120 Hz, autopilot 30 Hz, planner 10 Hz, "
        f"{duration:g} s simulated, median of {repeats}\n"
    )
    header = [
        "simulation tick [Hz]", "aircraft", "bare JSBSim [s]", "coupled run [s]",
        "coupled / bare", "coupled / bare aircraft by aircraft", "Python autopilot [s]",
        "Python autopilot / bare",
        "real time x (bare)", "real time x (coupled)", "planner [s]", "flight model [s]",
        "of which JSBSim frames [s]", "of which wrapper [s]", "rest of loop [s]",
        "of which load + trim [s]",
    ]  # fmt: skip
    print("| " + " | ".join(header) + " |")
    print("|" + "---:|" * len(header))
    for r in rows:
        b, c, p, m = r["bare_s"], r["coupled_s"], r["planner_s"], r["flight_model_s"]
        flag = "" if r["status"] == "ok" else f" ({r['status']})"
        cells = [
            f"{r['physics_hz']}", f"{r['aircraft']}", f"{b:.2f}", f"{c:.2f}{flag}",
            f"{c / b:.2f}", f"{r['coupled_over_bare_by_aircraft']:.2f}",
            f"{r['coupled_python_autopilot_s']:.2f}",
            f"{r['python_autopilot_over_bare']:.2f}", f"{duration / b:.0f}",
            f"{duration / c:.0f}", f"{p:.2f}", f"{m:.2f}", f"{r['jsbsim_frames_s']:.2f}",
            f"{r['model_wrapper_s']:.2f}", f"{c - p - m:.2f}", f"{r['load_and_trim_s']:.2f}",
        ]  # fmt: skip
        print("| " + " | ".join(cells) + " |")
    print(
        "\nWith the Python autopilot (compiled fleet laws): where the time goes [s], "
        "medians (fly = JSBSim frames + the autopilot's reads, laws and writes)\n"
    )
    header = [
        "simulation tick [Hz]", "aircraft", "bare JSBSim", "Python autopilot",
        "Python autopilot / bare", "... / bare aircraft by aircraft", "planner",
        "flight model", "of which fly", "of which wrapper", "rest of loop",
        "of which load + trim",
    ]  # fmt: skip
    print("| " + " | ".join(header) + " |")
    print("|" + "---:|" * len(header))
    for r in rows:
        b, c = r["bare_s"], r["coupled_python_autopilot_s"]
        p, m = r["python_autopilot_planner_s"], r["python_autopilot_flight_model_s"]
        flag = "" if r["python_autopilot_status"] == "ok" else f" ({r['python_autopilot_status']})"
        cells = [
            f"{r['physics_hz']}", f"{r['aircraft']}", f"{b:.2f}", f"{c:.2f}{flag}",
            f"{c / b:.2f}", f"{r['python_autopilot_over_bare_by_aircraft']:.2f}", f"{p:.2f}",
            f"{m:.2f}", f"{r['python_autopilot_fly_s']:.2f}",
            f"{r['python_autopilot_wrapper_s']:.2f}", f"{c - p - m:.2f}",
            f"{r['python_autopilot_load_and_trim_s']:.2f}",
        ]  # fmt: skip
        print("| " + " | ".join(cells) + " |")
    frame_rows = []
    if not args.no_frames:
        for n in args.sizes:
            row = {"aircraft": n, **autopilot_frames(n)}
            frame_rows.append(row)
    if frame_rows:
        print(
            "\nJSBSim frames only, steady flight, CPU us per aircraft-frame "
            "(minimum of 15 interleaved repeats; the system autopilot flown aircraft by "
            "aircraft, as the model flies it)\n"
        )
        print(
            "| aircraft | bare | bare, aircraft by aircraft | scheduler only | autopilot 30 Hz "
            "| autopilot 120 Hz | bare, caches disturbed | autopilot 30 Hz, caches disturbed |"
        )
        print("|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in frame_rows:
            b = r["bare_us_per_frame"]
            cells = [f"{r['aircraft']}", f"{b:.2f}"] + [
                f"{r[k]:.2f} ({(r[k] / b - 1) * 100:+.0f} %)"
                for k in ("bare_by_aircraft_us_per_frame",
                          "scheduler_only_us_per_frame", "autopilot_30hz_us_per_frame",
                          "autopilot_120hz_us_per_frame", "bare_disturbed_us_per_frame",
                          "autopilot_30hz_disturbed_us_per_frame")
            ]  # fmt: skip
            print("| " + " | ".join(cells) + " |")
    load_after = os.getloadavg()
    print(
        f"\nload average (1, 5, 15 min): before {', '.join(f'{x:.2f}' for x in load_before)}; "
        f"after {', '.join(f'{x:.2f}' for x in load_after)}"
    )
    if args.json is not None:
        payload = {
            "duration_s": duration,
            "repeats": repeats,
            "load_average_before": list(load_before),
            "load_average_after": list(load_after),
            "rows": rows,
            "autopilot_frames": frame_rows,
        }
        args.json.write_text(json.dumps(payload, indent=2) + "\n", "utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
