"""Batch throughput: complete pairwise kinematic runs per CPU-minute, ensembles against alone.

Runs the first ``--encounters`` encounters (default 200) of
``scenarios/studies/pairwise_random.toml`` flown by the ``--resolvers`` (default
``dnf``: 200 DNF runs) through the real batch engine (spawned worker processes,
every run folder, its metrics in the worker, and the batch reports
``batch_summary.csv``, ``batch_groups.csv``, ``batch_compare.csv``; no figures),
four times, each into a fresh folder: with ensembles (the default) and with every
run alone (``ensemble_runs=1``), each with 1 and with 2 workers. Reports

* runs per CPU-minute, CPU time counted over the whole process tree (this process
  plus every worker process, ``getrusage``; the study is loaded once before, and
  its loading time is printed apart, as are the parent's one-off imports);
* of ``--repeat`` batches per setting (default 3), the least wall and the least CPU
  time (load from other jobs only ever adds);
* wall time with 1 and 2 workers and the speed-up 2 over 1;
* the CPU ratio alone / ensembles, measured in the same run.

Run: ``.venv/bin/python benchmarks/bench_batch.py [--encounters 200] [--resolvers dnf]
[--repeat 3] [--json PATH]``. The machine's load average is printed too: on a shared machine the
numbers move.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.reports import folder_metrics, write_reports
from atm_dnf.batch import Study, load_study, run_batch
from atm_dnf.batch.engine import ENSEMBLE_MAX_RUNS
from atm_dnf.paths import scenarios_dir

MODES = {"ensembles": ENSEMBLE_MAX_RUNS, "alone": 1}
"""Benchmark mode -> most runs per ensemble."""
JOBS = (1, 2)


def tree_cpu_s() -> float:
    """CPU time [s] of this process and of its reaped child processes so far."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def warm_up_imports() -> None:
    """Import what the parent of every batch imports once (the engine's packing, the reports'
    statistics), so that the first setting measured does not pay it alone."""
    import analysis.statistics  # noqa: F401
    import atm_dnf.run.ensemble  # noqa: F401


def subset(study: Study, encounters: int, resolvers: list[str]) -> Study:
    """The runs of the first ``encounters`` encounters of a study, flown by ``resolvers``."""
    names = list(dict.fromkeys(r.labels["encounter"] for r in study.runs))[:encounters]
    keep = set(names)
    runs = tuple(
        r
        for r in study.runs
        if r.labels["encounter"] in keep and r.labels["planner.resolver"] in resolvers
    )
    return dataclasses.replace(study, runs=runs)


def timed_batch(study: Study, jobs: int, ensemble_runs: int) -> dict[str, float]:
    """Wall time [s], process-tree CPU time [s] and failures of one fresh batch + reports."""
    with tempfile.TemporaryDirectory() as tmp:
        cpu0, start = tree_cpu_s(), time.perf_counter()
        records = run_batch(
            study, Path(tmp), jobs=jobs, post=folder_metrics, ensemble_runs=ensemble_runs
        )
        write_reports(Path(tmp), figures=False)
        wall, cpu = time.perf_counter() - start, tree_cpu_s() - cpu0
    failed = sum(r["status"] != "ok" for r in records)
    return {"wall_s": wall, "cpu_s": cpu, "failed": float(failed)}


def best_of(study: Study, jobs: int, ensemble_runs: int, repeat: int) -> dict[str, float]:
    """The least wall and the least CPU time of ``repeat`` fresh batches (load on a shared
    machine only ever adds to either)."""
    runs = [timed_batch(study, jobs, ensemble_runs) for _ in range(repeat)]
    return {
        "wall_s": min(m["wall_s"] for m in runs),
        "cpu_s": min(m["cpu_s"] for m in runs),
        "failed": max(m["failed"] for m in runs),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encounters", type=int, default=200, help="encounters of the study")
    parser.add_argument(
        "--resolvers", default="dnf", help="comma-separated resolvers (dnf, none, mvp)"
    )
    parser.add_argument(
        "--repeat", type=int, default=3, help="batches per setting; the least times count"
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the figures here")
    args = parser.parse_args()
    resolvers = [r.strip() for r in args.resolvers.split(",") if r.strip()]
    started = time.process_time()
    study = subset(
        load_study(scenarios_dir() / "studies" / "pairwise_random.toml"),
        args.encounters,
        resolvers,
    )
    load_s = time.process_time() - started
    warm_up_imports()
    n = len(study.runs)
    print(
        f"pairwise_random: {args.encounters} encounters x {','.join(resolvers)} = {n} runs "
        f"(study loaded in {load_s:.2f} s CPU, not counted below)"
    )
    load_before = os.getloadavg()[0]
    print(f"load average before: {load_before:.2f} on {os.cpu_count()} CPUs")
    figures: dict[str, Any] = {
        "runs": n,
        "encounters": args.encounters,
        "resolvers": ",".join(resolvers),
        "study_load_cpu_s": load_s,
        "load_average_before": load_before,
        "ensemble_max_runs": ENSEMBLE_MAX_RUNS,
        "repeat": max(1, args.repeat),
    }
    for mode, ensemble_runs in MODES.items():
        for jobs in JOBS:
            m = best_of(study, jobs, ensemble_runs, max(1, args.repeat))
            rate = n / (m["cpu_s"] / 60.0)
            figures[f"{mode}_jobs{jobs}_wall_s"] = m["wall_s"]
            figures[f"{mode}_jobs{jobs}_cpu_s"] = m["cpu_s"]
            figures[f"{mode}_jobs{jobs}_runs_per_cpu_minute"] = rate
            figures[f"{mode}_jobs{jobs}_failed"] = m["failed"]
            print(
                f"{mode:9s} jobs={jobs}: wall {m['wall_s']:.1f} s, process-tree CPU "
                f"{m['cpu_s']:.1f} s, {rate:.0f} runs per CPU-minute, "
                f"{n / (m['wall_s'] / 60.0):.0f} runs per wall-minute, {m['failed']:.0f} failed, "
                f"load average {os.getloadavg()[0]:.2f}"
            )
        speedup = figures[f"{mode}_jobs1_wall_s"] / figures[f"{mode}_jobs2_wall_s"]
        figures[f"{mode}_speedup_2_over_1"] = speedup
        print(f"{mode:9s} speed-up 1 -> 2 workers: {speedup:.2f}x")
    ratio = figures["alone_jobs1_cpu_s"] / figures["ensembles_jobs1_cpu_s"]
    figures["alone_over_ensembles_cpu_jobs1"] = ratio
    print(f"CPU alone / ensembles (1 worker): {ratio:.2f}x")
    figures["load_average_after"] = os.getloadavg()[0]
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
