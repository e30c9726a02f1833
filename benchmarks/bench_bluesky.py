"""atm-dnf against BlueSky 1.1.1: simulated seconds per CPU second, side by side in one run.

* BlueSky (``bluesky-simulator==1.1.1``, the optional ``bluesky`` extra),
  headless (``bluesky.init(mode="sim", detached=True)``): ``SEED``,
  ``MCRE N`` (N random B744s in its reference area, lat and lon in
  [-1, 1] deg, 2,000-39,000 ft, 250-450 kt, random headings), ``ASAS ON``
  (state-based detection, 5 NM / 1,000 ft, look-ahead 300 s, every 1 s: the
  default ``asas_dt``), ``RESO MVP``, simdt 0.05 s (the default), flown with
  ``bluesky.sim.step()``.
* atm-dnf kinematic DNF: :func:`benchmarks.scenes.mcre_airspace`, the same
  traffic density (N 737s in the MCRE volume, each bound for a goal at least
  120 km away), flyable policy, 20 Hz physics, 1 Hz planner, 1 Hz log,
  product form with a 10 NM sensing radius (neighbour lists), protected
  radius 0.5 NM.
* atm-dnf MVP (the like-for-like line): the same scenario with
  ``resolver = "mvp"`` and BlueSky's zone, look-ahead and factor, every
  track seen (as BlueSky's detection).

Each side and N runs in its own process, ``--repeats`` times (interleaved;
the median run is reported, every repeat's figure kept); the figure is simulated seconds
over the CPU seconds of the stepping (``time.process_time`` inside the
process, after setup and a warm-up that loads numba's cache); the whole
process's CPU (``resource.getrusage(RUSAGE_CHILDREN)``, imports and setup
included) is reported too. The atm-dnf processes also write the run folder
(``write_run_folder``) and report its CPU time: the whole-run cost.

Run: ``.venv/bin/python benchmarks/bench_bluesky.py [--sizes 100 1000]
[--seconds S] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

SIDES = ("bluesky", "dnf", "mvp")
SIZES = (100, 1000)
SIMULATED_S = 60.0


def fly_bluesky(n: int, seconds: float, seed: int, workdir: Path) -> dict[str, Any]:
    """BlueSky headless in this process: MCRE n, ASAS ON, RESO MVP, ``seconds`` simulated."""
    import bluesky as bs
    from bluesky.stack import simstack

    with contextlib.redirect_stdout(sys.stderr):
        bs.init(mode="sim", detached=True, workdir=str(workdir))
        for command in (f"SEED {seed}", f"MCRE {n}", "ASAS ON", "RESO MVP"):
            bs.stack.stack(command)
        simstack.process()
        bs.sim.step()  # INIT -> OP (there is traffic), first step
        start_simt, start = float(bs.sim.simt), time.process_time()
        while bs.sim.simt < start_simt + seconds - 1e-9:
            bs.sim.step()
        cpu = time.process_time() - start
    return {
        "aircraft": int(bs.traf.ntraf),
        "simulated_s": float(bs.sim.simt) - start_simt,
        "cpu_s": cpu,
        "simdt_s": float(bs.sim.simdt),
        "asas_dt_s": float(bs.traf.asastimer.dt_act),
        "detection": type(bs.traf.cd.__dict__["_refobj"]).__name__,
        "resolution": type(bs.traf.cr.__dict__["_refobj"]).__name__,
        "conflict_pairs_seen": len(set(bs.traf.cd.confpairs_all)),
    }


def fly_atm_dnf(resolver: str, n: int, seconds: float, seed: int, out: Path) -> dict[str, Any]:
    """atm-dnf in this process: the MCRE-density scenario, then its run folder."""
    from atm_dnf.run.folder import write_run_folder
    from atm_dnf.run.simulation import Simulation
    from benchmarks.scenes import mcre_airspace

    Simulation(mcre_airspace(8, resolver=resolver, duration_s=2.0, seed=seed)).run()  # warm-up
    scenario = mcre_airspace(n, resolver=resolver, duration_s=seconds, seed=seed)
    start = time.process_time()
    result = Simulation(scenario).run()
    cpu = time.process_time() - start
    start = time.process_time()
    write_run_folder(result, out)
    write_cpu = time.process_time() - start
    return {
        "aircraft": n,
        "status": result.status,
        "simulated_s": float(result.t_s[-1]),
        "cpu_s": cpu,
        "write_folder_cpu_s": write_cpu,
        "pairs_rows": sum(1 for _ in (out / "pairs.csv").open()) - 1,
        "losses_of_clearance": int(
            sum(1 for line in (out / "events.csv").open() if "loss_of_clearance" in line)
        ),
    }


def child(side: str, n: int, seconds: float, seed: int) -> dict[str, Any]:
    """One measurement in this process (``--child``)."""
    with tempfile.TemporaryDirectory() as tmp:
        if side == "bluesky":
            return fly_bluesky(n, seconds, seed, Path(tmp))
        return fly_atm_dnf(side, n, seconds, seed, Path(tmp) / "run")


def measure(side: str, n: int, seconds: float, seed: int) -> dict[str, Any]:
    """Run :func:`child` in a fresh process; add the whole process's CPU time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(
        [sys.executable, __file__, "--child", side, "--sizes", str(n), "--seconds", str(seconds),
         "--seed", str(seed)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    figures["process_cpu_s"] = (after.ru_utime + after.ru_stime) - (
        before.ru_utime + before.ru_stime
    )
    figures["sim_s_per_cpu_s"] = figures["simulated_s"] / figures["cpu_s"]
    return figures


def main(argv: list[str] | None = None) -> int:
    """Measure every side at every N and print the table (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--seconds", type=float, default=SIMULATED_S, help="simulated time [s]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3, help="processes per side and N (median)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--child", choices=SIDES, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(args.child, args.sizes[0], args.seconds, args.seed)))
        return 0
    report: dict[str, Any] = {
        "simulated_s": args.seconds,
        "repeats": args.repeats,
        "seed": args.seed,
        "sizes": {},
    }
    print(f"simulated seconds per CPU second, {args.seconds:g} s simulated")
    print(f"{'N':>6} {'BlueSky':>9} {'DNF':>9} {'MVP':>9} {'DNF/BS':>7} {'MVP/BS':>7}"
          f" {'DNF write s':>11}")  # fmt: skip
    for n in args.sizes:
        runs: dict[str, list[dict[str, Any]]] = {side: [] for side in SIDES}
        for _ in range(args.repeats):  # interleaved, so that every side sees the same load
            for side in SIDES:
                runs[side].append(measure(side, n, args.seconds, args.seed))
        row: dict[str, Any] = {}
        for side in SIDES:
            ranked = sorted(runs[side], key=lambda r: r["sim_s_per_cpu_s"])
            row[side] = dict(ranked[len(ranked) // 2])  # the median run
            row[side]["repeats_sim_s_per_cpu_s"] = [r["sim_s_per_cpu_s"] for r in runs[side]]
        bs_rate = row["bluesky"]["sim_s_per_cpu_s"]
        row["dnf_over_bluesky"] = row["dnf"]["sim_s_per_cpu_s"] / bs_rate
        row["mvp_over_bluesky"] = row["mvp"]["sim_s_per_cpu_s"] / bs_rate
        report["sizes"][str(n)] = row
        print(
            f"{n:>6} {bs_rate:>9.1f} {row['dnf']['sim_s_per_cpu_s']:>9.1f}"
            f" {row['mvp']['sim_s_per_cpu_s']:>9.1f} {row['dnf_over_bluesky']:>6.2f}x"
            f" {row['mvp_over_bluesky']:>6.2f}x {row['dnf']['write_folder_cpu_s']:>11.2f}"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
