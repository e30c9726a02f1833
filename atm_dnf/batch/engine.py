"""Run a study's runs on a local process pool or a Dask distributed cluster.

Both go through one code path: a ``concurrent.futures.Executor`` (a
``ProcessPoolExecutor``, or the executor of a ``distributed.Client``), ``submit``
per unit of work, ``as_completed`` to collect. Local workers are forked where
that is safe (:func:`local_start_method`: Linux, a single-threaded parent), so
they start with the parent's imports and exit without an interpreter teardown;
elsewhere they are spawned.
A unit is an ensemble (:func:`pack`): the runs still to do whose scenarios share
an :func:`~atm_dnf.run.ensemble.ensemble_key`, in chunks of at most
:data:`ENSEMBLE_MAX_RUNS` and at least ``2 x jobs`` chunks in all, flown as one
vectorised simulation by :func:`~atm_dnf.batch.job.run_ensemble`; every other
run is a unit of its own. Each run of an ensemble is still published alone.
Runs already published in ``DIR/runs`` are skipped without being submitted,
so an interrupted batch run again finishes only the rest; leftover
``DIR/.tmp-*`` staging folders of a killed batch (each holds atm-dnf's marker)
are removed first, and nothing else is: a folder in ``DIR/runs`` that this
engine did not publish is never removed (a planned run id taken by such a folder
is refused, exit 2). Whether ``DIR`` may be used at all (same study, by content
hash) is :mod:`atm_dnf.outputs`' decision, taken by the caller.

A Dask scheduler is reached within :data:`SCHEDULER_TIMEOUT_S` or refused with
one line (exit 2) before anything is written. Local workers ignore SIGINT: a
Ctrl-C reaches the parent only, which stops the workers; running the same
command again resumes.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import shutil
import signal
import socket
import sys
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from atm_dnf.batch.job import (
    RUNS,
    TMP_PREFIX,
    PostProcess,
    final_dir,
    read_record,
    record_failure,
    run_ensemble,
)
from atm_dnf.batch.like_for_like import like_for_like
from atm_dnf.batch.progress import ProgressBar
from atm_dnf.batch.study import RunSpec, Study
from atm_dnf.errors import InputError
from atm_dnf.outputs import MARKER, read_marker

PLAN = "batch_plan.json"
SCHEDULER_TIMEOUT_S = 10.0
"""Longest wait for a Dask scheduler to answer [s]."""
ENSEMBLE_MAX_RUNS = 50
"""Most runs flown as one ensemble (one unit of work). At 50 pairwise encounters the
loop's per-tick cost is shared so widely that writing the folders dominates."""
UNITS_PER_JOB = 2
"""At least this many ensembles per worker, so that every worker stays busy."""


def pack(
    runs: Sequence[RunSpec], jobs: int, max_runs: int = ENSEMBLE_MAX_RUNS
) -> list[list[RunSpec]]:
    """Units of work: runs of one ensemble key together, every other run alone.

    Runs of one key are ordered by duration (so an ensemble's encounters stop at
    about the same time) and cut into equal chunks of at most ``max_runs``, with at
    least ``UNITS_PER_JOB * jobs`` units over all keys when there are enough runs.
    ``max_runs = 1`` flies every run alone. The result depends only on the runs and
    the two numbers, never on the executor.
    """
    from atm_dnf.run.ensemble import ensemble_key

    groups: dict[Any, list[RunSpec]] = {}
    units: list[list[RunSpec]] = []
    for spec in runs:
        key = ensemble_key(spec.scenario) if max_runs > 1 else None
        if key is None:
            units.append([spec])
        else:
            groups.setdefault(key, []).append(spec)
    packable = sum(len(g) for g in groups.values())
    if packable == 0:
        return units
    size = max(1, min(max_runs, packable // (UNITS_PER_JOB * max(1, jobs))))
    for group in groups.values():
        group.sort(key=lambda r: r.scenario.simulation.duration_s)
        chunks = math.ceil(len(group) / size)
        bounds = [round(k * len(group) / chunks) for k in range(chunks + 1)]
        units.extend(group[a:b] for a, b in itertools.pairwise(bounds))
    return units


def study_hash(study: Study) -> str:
    """Content hash of a study: SHA-256 of its name, grid keys and resolved run ids in order
    (each run id hashes its resolved scenario), so a changed scenario is another study."""
    content = {
        "study": study.name,
        "grid_keys": list(study.grid_keys),
        "runs": [r.run_id for r in study.runs],
    }
    return hashlib.sha256(json.dumps(content).encode("utf-8")).hexdigest()


def finished_ids(out: Path) -> set[str]:
    """Ids of the runs published in ``out/runs`` (with a readable record)."""
    runs = out / RUNS
    if not runs.is_dir():
        return set()
    return {p.name for p in runs.iterdir() if p.is_dir() and read_record(p) is not None}


def clean_stale(out: Path) -> int:
    """Remove the ``out/.tmp-*`` staging folders a killed batch left; return how many.

    Only those holding atm-dnf's marker (written right after the staging folder is made),
    or nothing but a marker file that is empty or cut short (killed between the two, or
    while the marker was being written), are removed. Nothing else is: a folder in
    ``out/runs`` without a record was not published by this engine.
    """
    stale = [
        p
        for p in out.glob(TMP_PREFIX + "*")
        if p.is_dir() and (read_marker(p) is not None or _killed_while_marking(p))
    ]
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    return len(stale)


def _killed_while_marking(folder: Path) -> bool:
    """``folder`` holds nothing, or only a file named like the marker (no valid marker)."""
    return all(entry.name == MARKER and entry.is_file() for entry in folder.iterdir())


def foreign_run_folders(study: Study, out: Path) -> list[Path]:
    """Folders ``out/runs/<id>`` of planned runs that this engine did not publish."""
    return [
        final_dir(out, r.run_id)
        for r in study.runs
        if final_dir(out, r.run_id).exists() and read_record(final_dir(out, r.run_id)) is None
    ]


def pending_runs(study: Study, out: Path, retry_failed: bool = False) -> list[RunSpec]:
    """The runs of ``study`` still to run in ``out`` (read only: nothing is changed)."""
    done = finished_ids(out)
    todo = []
    for spec in study.runs:
        if spec.run_id in done:
            record = read_record(final_dir(out, spec.run_id))
            if not (retry_failed and record is not None and record.get("status") != "ok"):
                continue
        todo.append(spec)
    return todo


def check_scheduler(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> None:
    """One-line InputError unless something accepts TCP connections at ``address``
    (``tcp://HOST:PORT``) within ``timeout_s`` [s]."""
    parsed = urlparse(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parsed.hostname, parsed.port
    except ValueError:
        host, port = None, None
    if parsed.scheme not in ("tcp", "tls") or not host or port is None:
        raise InputError([f"--scheduler: expected tcp://HOST:PORT, got {address!r}"])
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as err:
        reason = os.strerror(err.errno) if err.errno else "no answer"
        raise InputError(
            [
                f"--scheduler {address}: expected a Dask scheduler, got no connection within "
                f"{timeout_s:g} s ({reason}); nothing was written"
            ]
        ) from None


def _ignore_sigint() -> None:
    """Worker initialiser: Ctrl-C is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes (after a Ctrl-C: do not wait for their runs)."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        process.terminate()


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


def local_start_method() -> str:
    """How local workers start: ``"fork"`` on Linux from a single-threaded parent, else
    ``"spawn"``.

    A forked worker starts with the modules the parent has already imported (the
    engine, the ensemble loop, numpy, pandas, numba: about 0.5 s of imports a spawned
    worker pays again) and leaves with ``os._exit``, without the 0.15-0.25 s of
    interpreter teardown a spawned worker spends. Forking is only safe while no other
    thread can hold a lock at the fork (a tqdm bar's monitor thread, a Dask client,
    a notebook's threads), so any second thread means spawn; so do macOS (where
    system frameworks are not fork-safe) and Windows. Runs are bit-identical either way.
    """
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _worker_pid() -> int:
    """A no-op unit: makes a fresh pool start its workers."""
    return os.getpid()


@contextmanager
def make_executor(jobs: int, scheduler: str | None) -> Iterator[cf.Executor]:
    """A local process pool (:func:`local_start_method`), or a Dask cluster's executor.

    A forked pool's workers are started before it is returned (it starts all of them
    at its first task), so that threads the caller starts afterwards (a progress
    bar's) come after the fork.

    Raises
    ------
    InputError
        The scheduler cannot be reached within :data:`SCHEDULER_TIMEOUT_S`.
    """
    if scheduler is None:
        method = local_start_method()
        with cf.ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=multiprocessing.get_context(method),
            initializer=_ignore_sigint,
        ) as pool:
            try:
                if method == "fork":
                    pool.submit(_worker_pid).result()
                yield pool
            except BaseException:
                _stop_workers(pool)  # before shutdown, which forgets the processes
                pool.shutdown(wait=False, cancel_futures=True)
                raise
        return
    check_scheduler(scheduler)
    from distributed import Client

    try:
        client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
    except (OSError, TimeoutError) as err:
        raise InputError(
            [
                f"--scheduler {scheduler}: expected a Dask scheduler, got no answer within "
                f"{SCHEDULER_TIMEOUT_S:g} s ({type(err).__name__}); nothing was written"
            ]
        ) from None
    try:
        executor = client.get_executor(pure=False)
        try:
            yield executor
        finally:
            executor.shutdown(wait=False)
    finally:
        client.close()


@contextmanager
def _executor(given: cf.Executor | None, jobs: int, scheduler: str | None) -> Iterator[cf.Executor]:
    if given is not None:
        yield given
        return
    with make_executor(max(1, jobs), scheduler) as made:
        yield made


def run_batch(
    study: Study,
    out: Path,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    post: PostProcess | None = None,
    progress: ProgressBar | None = None,
    retry_failed: bool = False,
    executor: cf.Executor | None = None,
    ensemble_runs: int = ENSEMBLE_MAX_RUNS,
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
    executor : Executor, optional
        One already made by :func:`make_executor` (the CLI connects before writing);
        default: made here from ``jobs`` and ``scheduler`` when there is work.
    ensemble_runs : int
        Most runs per ensemble (:func:`pack`); 1 flies every run alone.

    Raises
    ------
    InputError
        A planned run's folder in ``out/runs`` was not published by this engine.

    Returns
    -------
    list of dict
        The record of every run of the study, in the study's order.
    """
    out = out.resolve()  # workers of a cluster do not share our working directory
    foreign = foreign_run_folders(study, out)
    if foreign:
        raise InputError(
            [
                f"{foreign[0]}: expected a run folder published by this batch (batch_run.json), "
                "got a folder atm-dnf did not make; move it away, nothing was changed"
            ]
        )
    out.mkdir(parents=True, exist_ok=True)
    clean_stale(out)
    write_plan(study, out)
    todo: Sequence[RunSpec] = pending_runs(study, out, retry_failed)
    for spec in todo:  # a failed run to retry: its own published folder goes
        if read_record(final_dir(out, spec.run_id)) is not None:
            shutil.rmtree(final_dir(out, spec.run_id), ignore_errors=True)
    for _ in range(len(study.runs) - len(todo)):
        if progress is not None:
            progress.update("ok", skipped=True)
    if todo:
        units = pack(todo, jobs, ensemble_runs)
        with _executor(executor, jobs, scheduler) as pool:
            futures = {pool.submit(run_ensemble, unit, out, post): unit for unit in units}
            for future in cf.as_completed(futures):
                try:
                    records = future.result()  # the job records failures of the runs itself
                except BrokenProcessPool:
                    raise  # a worker process died: stop; running again resumes
                except Exception as err:  # the worker could not report (Dask: worker lost)
                    reason = f"{type(err).__name__}: {err}"
                    records = [
                        read_record(final_dir(out, spec.run_id))
                        or record_failure(spec, out, reason)
                        for spec in futures[future]
                    ]
                for record in records:
                    if progress is not None:
                        progress.update(str(record.get("status")), bool(record.get("skipped")))
    published = (read_record(final_dir(out, spec.run_id)) for spec in study.runs)
    return [r for r in published if r is not None]
