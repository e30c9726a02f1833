"""Batch throughput: pairwise kinematic encounters per CPU-minute, speed-up from 1 to 2 workers.

Runs the first ``--encounters`` encounters of ``scenarios/studies/pairwise_random.toml``
(each flown by dnf, none and mvp: 3 runs per encounter) through the real batch
runner (spawned worker processes, run folders, per-run metrics), once with 1
worker and once with 2, each into a fresh folder. Reports

* runs per CPU-minute (CPU time of the worker processes, from getrusage), and the
  mean worker wall time per run of each resolver (CPU-bound on a quiet machine);
* wall time with 1 and 2 workers and the speed-up.

Run: ``.venv/bin/python benchmarks/bench_batch.py [--encounters 20]``. The
machine's load average is printed too: on a shared machine the numbers move.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from analysis.reports import folder_metrics
from atm_dnf.batch import Study, load_study, run_batch
from atm_dnf.paths import scenarios_dir


def children_cpu_s() -> float:
    """CPU time [s] of the reaped child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def subset(study: Study, encounters: int) -> Study:
    """The runs of the first ``encounters`` encounters of a study."""
    names = list(dict.fromkeys(r.labels["encounter"] for r in study.runs))[:encounters]
    keep = tuple(r for r in study.runs if r.labels["encounter"] in set(names))
    return dataclasses.replace(study, runs=keep)


def timed_batch(study: Study, jobs: int) -> tuple[float, float, list[dict]]:
    """(wall time [s], worker CPU time [s], records) of one fresh batch."""
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = children_cpu_s()
        start = time.perf_counter()
        records = run_batch(study, Path(tmp), jobs=jobs, post=folder_metrics)
        wall = time.perf_counter() - start
        cpu = children_cpu_s() - cpu0
    return wall, cpu, records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encounters", type=int, default=20, help="encounters (x3 resolvers)")
    args = parser.parse_args()
    study = subset(
        load_study(scenarios_dir() / "studies" / "pairwise_random.toml"), args.encounters
    )
    n = len(study.runs)
    print(f"pairwise_random: {args.encounters} encounters x 3 resolvers = {n} runs")
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    results = {}
    for jobs in (1, 2):
        wall, cpu, records = timed_batch(study, jobs)
        failed = sum(r["status"] != "ok" for r in records)
        results[jobs] = wall
        print(
            f"jobs={jobs}: wall {wall:.1f} s, worker CPU {cpu:.1f} s, "
            f"{n / (cpu / 60.0):.0f} runs per CPU-minute, {n / (wall / 60.0):.0f} runs per "
            f"wall-minute, {failed} failed, load average {os.getloadavg()[0]:.2f}"
        )
        if jobs == 1:
            by: dict[str, list[float]] = {}
            for r in records:
                by.setdefault(str(r["labels"]["planner.resolver"]), []).append(r["wall_time_s"])
            for resolver, times in sorted(by.items()):
                mean = sum(times) / len(times)
                print(f"  {resolver:4s}: {mean:.3f} s worker wall time per run (1 worker)")
    print(f"speed-up 1 -> 2 workers: {results[1] / results[2]:.2f}x")


if __name__ == "__main__":
    main()
