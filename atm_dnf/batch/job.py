"""One batch run inside a worker process: simulate, measure, publish atomically.

The run folder is written to ``DIR/.tmp-<id>-<nonce>`` (made first with
atm-dnf's marker, :data:`atm_dnf.outputs.MARKER`, so that a batch resumed after
a kill removes only staging folders it made) and published with one
``os.replace`` to ``DIR/runs/<id>``, so ``DIR/runs`` only ever holds complete
folders. ``DIR/runs/<id>/batch_run.json`` is the run's record: its labels,
geometry, status, reason, wall time and metrics. A run that is already
published is not run again; a run that raises is recorded as failed with the
reason (the batch goes on).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from atm_dnf.batch.study import RunSpec
from atm_dnf.outputs import Owner, write_marker

RECORD = "batch_run.json"
RUNS = "runs"
TMP_PREFIX = ".tmp-"

STAGING_OWNER = "batch-run"
"""The marker's command in a run's staging folder."""

PostProcess = Callable[[Path], dict[str, float]]
"""Metrics of a written run folder (computed in the worker, stored in the record)."""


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
    """Run ``spec`` unless already published; return its record.

    Parameters
    ----------
    spec : RunSpec
    out : Path
        The batch folder (shared by every worker).
    post : callable, optional
        Metrics of the run folder, stored in the record.
    """
    from atm_dnf.run.execute import execute_run

    final = final_dir(out, spec.run_id)
    existing = read_record(final)
    if existing is not None:
        existing["skipped"] = True
        return existing
    tmp = make_staging(out, spec.run_id)
    started = time.perf_counter()
    status, reason = "failed", ""
    try:
        outcome = execute_run(spec.scenario, tmp, plots=False)
        status, reason = outcome.status, outcome.reason
    except Exception as err:  # any crash of one run is recorded, the batch goes on
        reason = f"{type(err).__name__}: {err}".replace("\n", " ")
        (tmp / "traceback.txt").write_text(traceback.format_exc(), encoding="utf-8")
    metrics: dict[str, float] = {}
    if post is not None and (tmp / "manifest.json").is_file():
        try:
            metrics = post(tmp)
        except Exception as err:  # metrics of a broken folder: keep the run, say why
            reason = (reason + "; " if reason else "") + f"metrics: {type(err).__name__}: {err}"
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
    publish(tmp, final)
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
