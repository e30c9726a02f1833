"""Run a study's runs on a local process pool or a Dask distributed cluster.

Both go through one code path: a ``concurrent.futures.Executor`` (a
``ProcessPoolExecutor`` with the ``spawn`` start method, or the executor of a
``distributed.Client``), ``submit`` per run, ``as_completed`` to collect.
Runs already published in ``DIR/runs`` are skipped without being submitted,
so an interrupted batch run again finishes only the rest; leftover
``DIR/.tmp-*`` folders of a killed batch are removed first.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import shutil
from collections.abc import Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from atm_dnf.batch.job import (
    RUNS,
    TMP_PREFIX,
    PostProcess,
    final_dir,
    read_record,
    record_failure,
    run_one,
)
from atm_dnf.batch.like_for_like import like_for_like
from atm_dnf.batch.progress import ProgressBar
from atm_dnf.batch.study import RunSpec, Study

PLAN = "batch_plan.json"


def finished_ids(out: Path) -> set[str]:
    """Ids of the runs published in ``out/runs`` (with a readable record)."""
    runs = out / RUNS
    if not runs.is_dir():
        return set()
    return {p.name for p in runs.iterdir() if p.is_dir() and read_record(p) is not None}


def clean_stale(out: Path) -> int:
    """Remove ``out/.tmp-*`` folders left by a killed batch, and run folders without a
    readable record (never published by this runner); return how many."""
    stale = list(out.glob(TMP_PREFIX + "*"))
    runs = out / RUNS
    if runs.is_dir():
        stale += [p for p in runs.iterdir() if p.is_dir() and read_record(p) is None]
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    return len(stale)


def write_plan(study: Study, out: Path) -> None:
    """``out/batch_plan.json``: the study's name, grid keys and every planned run id."""
    plan = {
        "study": study.name,
        "study_file": str(study.path),
        "grid_keys": list(study.grid_keys),
        "runs": [{"run_id": r.run_id, "labels": dict(r.labels)} for r in study.runs],
        "like_for_like": like_for_like(study.runs),  # issue 11: what differs between resolvers
    }
    tmp = out / (PLAN + ".tmp")
    tmp.write_text(json.dumps(plan, indent=2, default=str), encoding="utf-8")
    os.replace(tmp, out / PLAN)


@contextmanager
def make_executor(jobs: int, scheduler: str | None) -> Iterator[cf.Executor]:
    """A local spawn-based process pool, or a Dask cluster's executor."""
    if scheduler is None:
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            try:
                yield pool
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        return
    from distributed import Client

    client = Client(scheduler, timeout="20s")
    try:
        executor = client.get_executor(pure=False)
        try:
            yield executor
        finally:
            executor.shutdown(wait=False)
    finally:
        client.close()


def run_batch(
    study: Study,
    out: Path,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    post: PostProcess | None = None,
    progress: ProgressBar | None = None,
    retry_failed: bool = False,
) -> list[dict[str, Any]]:
    """Run every run of ``study`` not yet published in ``out``; return all records.

    Parameters
    ----------
    study : Study
    out : Path
        Batch folder; runs go to ``out/runs/<id>``.
    jobs : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str, optional
        Dask scheduler address (``tcp://host:port``).
    post : callable, optional
        Per-run metrics computed in the worker (see :mod:`atm_dnf.batch.job`).
    progress : ProgressBar, optional
    retry_failed : bool
        Run again the runs recorded as failed.

    Returns
    -------
    list of dict
        The record of every run of the study, in the study's order.
    """
    out = out.resolve()  # workers of a cluster do not share our working directory
    out.mkdir(parents=True, exist_ok=True)
    clean_stale(out)
    write_plan(study, out)
    done = finished_ids(out)
    if retry_failed:
        for ident in sorted(done):
            record = read_record(final_dir(out, ident))
            if record is not None and record.get("status") != "ok":
                shutil.rmtree(final_dir(out, ident), ignore_errors=True)
                done.discard(ident)
    todo: Sequence[RunSpec] = [r for r in study.runs if r.run_id not in done]
    for _ in range(len(study.runs) - len(todo)):
        if progress is not None:
            progress.update("ok", skipped=True)
    if todo:
        with make_executor(max(1, jobs), scheduler) as executor:
            futures = {executor.submit(run_one, spec, out, post): spec for spec in todo}
            for future in cf.as_completed(futures):
                try:
                    record = future.result()  # run_one records failures of the run itself
                except BrokenProcessPool:
                    raise  # a worker process died: stop; running again resumes
                except Exception as err:  # the worker could not report (Dask: worker lost)
                    record = record_failure(futures[future], out, f"{type(err).__name__}: {err}")
                if progress is not None:
                    progress.update(str(record.get("status")), bool(record.get("skipped")))
    records = []
    for spec in study.runs:
        record = read_record(final_dir(out, spec.run_id))
        if record is not None:
            records.append(record)
    return records
