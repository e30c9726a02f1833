"""Batch runs inside a worker process: simulate, measure, publish atomically.

The run folder is written to ``DIR/.tmp-<id>-<nonce>`` (made first with
atm-dnf's marker, :data:`atm_dnf.outputs.MARKER`, so that a batch resumed after
a kill removes only staging folders it made) and published with one
``os.replace`` to ``DIR/runs/<id>``, so ``DIR/runs`` only ever holds complete
folders. ``DIR/runs/<id>/batch_run.json`` is the run's record: its labels,
geometry, status, reason, wall time and metrics. A run that is already
published is not run again; a run that raises is recorded as failed with the
reason (the batch goes on).

:func:`run_ensemble` flies a list of compatible runs as one vectorised
ensemble (:mod:`atm_dnf.run.ensemble`) and publishes each run as above, run by
run; if the ensemble fails, its runs are flown one by one by :func:`run_one`,
so a failing run is recorded with its own reason and the others lose nothing.
The metrics (``post``) are computed from the tables the writer just wrote, in
memory (:func:`atm_dnf.run.folder.write_run_tables`), not by reading the files back.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from atm_dnf.batch.study import RunSpec
from atm_dnf.outputs import Owner, write_marker
from atm_dnf.run.reader import RunFolder

if TYPE_CHECKING:
    from atm_dnf.run.simulation import RunResult

RECORD = "batch_run.json"
RUNS = "runs"
TMP_PREFIX = ".tmp-"

STAGING_OWNER = "batch-run"
"""The marker's command in a run's staging folder."""

PostProcess = Callable[[RunFolder], dict[str, float]]
"""Metrics of a written run folder, given its tables as the writer wrote them
(computed in the worker, stored in the record)."""


def final_dir(out: Path, ident: str) -> Path:
    """``out/runs/<id>``."""
    return out / RUNS / ident


def read_record(folder: Path) -> dict[str, Any] | None:
    """The record of a published run folder, or None."""
    try:
        record: dict[str, Any] = json.loads((folder / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item"):  # numpy scalars
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else str(value)
    return value


def make_staging(out: Path, ident: str) -> Path:
    """``out/.tmp-<id>-<nonce>``, created with atm-dnf's marker."""
    tmp = out / f"{TMP_PREFIX}{ident}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    write_marker(tmp, Owner(STAGING_OWNER, argv=()))
    return tmp


def run_one(spec: RunSpec, out: Path, post: PostProcess | None = None) -> dict[str, Any]:
    """Run ``spec`` alone unless already published; return its record.

    Parameters
    ----------
    spec : RunSpec
    out : Path
        The batch folder (shared by every worker).
    post : callable, optional
        Metrics of the run folder, stored in the record.
    """
    from atm_dnf.run.execute import simulate

    existing = _published(out, spec)
    if existing is not None:
        return existing
    started = time.perf_counter()
    try:
        result = simulate(spec.scenario)
    except Exception as err:  # any crash of one run is recorded, the batch goes on
        tmp = make_staging(out, spec.run_id)
        (tmp / "traceback.txt").write_text(traceback.format_exc(), encoding="utf-8")
        return _publish_record(spec, out, tmp, "failed", _reason(err), started, {})
    return publish_result(spec, out, result, post, started)


def run_ensemble(
    specs: Sequence[RunSpec], out: Path, post: PostProcess | None = None
) -> list[dict[str, Any]]:
    """Run ``specs`` (one common ensemble key) as one ensemble; the record of each.

    Runs already published are skipped. A single run, or an ensemble that fails
    (:class:`~atm_dnf.run.ensemble.EnsembleFailure` or any other error), is flown
    run by run with :func:`run_one`.

    Parameters
    ----------
    specs : sequence of RunSpec
        Runs whose scenarios share one :func:`~atm_dnf.run.ensemble.ensemble_key`.
    out : Path
        The batch folder.
    post : callable, optional
        Metrics of each run folder, stored in its record.

    Returns
    -------
    list of dict
        One record per run of ``specs``, in order.
    """
    from atm_dnf.run.ensemble import EnsembleSimulation

    records: dict[str, dict[str, Any]] = {}
    todo = []
    for spec in specs:
        existing = _published(out, spec)
        if existing is not None:
            records[spec.run_id] = existing
        else:
            todo.append(spec)
    results = None
    if len(todo) > 1:
        started = time.perf_counter()
        try:
            results = EnsembleSimulation([spec.scenario for spec in todo]).run()
        except Exception:  # flown one by one below: each run says for itself what failed
            results = None
        share = (time.perf_counter() - started) / len(todo)
    for i, spec in enumerate(todo):
        if results is None:
            records[spec.run_id] = run_one(spec, out, post)
        else:  # this run's share of the ensemble's wall time, then its own writing
            begun = time.perf_counter() - share
            records[spec.run_id] = publish_result(spec, out, results[i], post, begun)
    return [records[spec.run_id] for spec in specs]


def publish_result(
    spec: RunSpec, out: Path, result: RunResult, post: PostProcess | None, started: float
) -> dict[str, Any]:
    """Write ``result``'s run folder to a staging folder, measure it, publish it; its record.

    ``started`` is the :func:`time.perf_counter` reading the record's wall time
    counts from.
    """
    from atm_dnf.run.folder import write_run_tables

    tmp = make_staging(out, spec.run_id)
    status, reason = "failed", ""
    tables = None
    try:
        tables = write_run_tables(result, tmp)
        status, reason = result.status, result.reason
    except Exception as err:  # a folder that cannot be written is this run's failure
        reason = _reason(err)
        (tmp / "traceback.txt").write_text(traceback.format_exc(), encoding="utf-8")
    metrics: dict[str, float] = {}
    if post is not None and tables is not None:
        try:
            metrics = post(tables)
        except Exception as err:  # metrics of a broken folder: keep the run, say why
            reason = (reason + "; " if reason else "") + f"metrics: {type(err).__name__}: {err}"
    return _publish_record(spec, out, tmp, status, reason, started, metrics)


def _published(out: Path, spec: RunSpec) -> dict[str, Any] | None:
    """The record of ``spec`` if already published (marked skipped), else None."""
    existing = read_record(final_dir(out, spec.run_id))
    if existing is not None:
        existing["skipped"] = True
    return existing


def _reason(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}".replace("\n", " ")


def _publish_record(
    spec: RunSpec,
    out: Path,
    tmp: Path,
    status: str,
    reason: str,
    started: float,
    metrics: dict[str, float],
) -> dict[str, Any]:
    """Write ``batch_run.json`` into ``tmp`` and publish ``tmp`` as the run's folder."""
    record = {
        "run_id": spec.run_id,
        "labels": dict(spec.labels),
        "geometry": dict(spec.geometry),
        "status": status,
        "reason": reason,
        "wall_time_s": time.perf_counter() - started,
        "metrics": metrics,
    }
    (tmp / RECORD).write_text(json.dumps(_jsonable(record), indent=2), encoding="utf-8")
    publish(tmp, final_dir(out, spec.run_id))
    return record


def record_failure(spec: RunSpec, out: Path, reason: str) -> dict[str, Any]:
    """Publish a failed record for a run whose worker could not report (e.g. it died)."""
    tmp = make_staging(out, spec.run_id)
    record = {
        "run_id": spec.run_id,
        "labels": dict(spec.labels),
        "geometry": dict(spec.geometry),
        "status": "failed",
        "reason": reason.replace("\n", " "),
        "wall_time_s": float("nan"),
        "metrics": {},
    }
    (tmp / RECORD).write_text(json.dumps(_jsonable(record), indent=2), encoding="utf-8")
    publish(tmp, final_dir(out, spec.run_id))
    return record


def publish(tmp: Path, final: Path) -> None:
    """Move ``tmp`` to ``final`` atomically; if another worker won, drop ``tmp``."""
    final.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(tmp, final)
    except OSError:
        if read_record(final) is None:
            raise
        shutil.rmtree(tmp, ignore_errors=True)
