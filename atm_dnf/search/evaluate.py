"""Evaluate a population of points as one batch of runs on the study engine.

Every point becomes one :class:`~atm_dnf.batch.study.RunSpec` (two with
``model = "both"``), run by :func:`atm_dnf.batch.job.run_one` on the
executor of :func:`atm_dnf.batch.engine.make_executor` (a local process
pool or a Dask cluster) into ``DIR/evaluations/runs/<run id>``, with the
one-model objectives computed in the worker
(:func:`atm_dnf.search.objective.run_metrics`). A run already published
there is not run again, so a population interrupted half-way finishes only
the rest.

:class:`Evaluator` keeps the search's history: a point already in the
history of an interrupted search (same position, same :func:`point_key`)
is replayed from it without running; a point evaluated earlier in the same
search is answered from the cache. After each batch the whole history is
rewritten atomically.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import sys
from collections.abc import Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from atm_dnf.batch.job import final_dir, run_one
from atm_dnf.batch.study import RunSpec, run_id
from atm_dnf.errors import InputError
from atm_dnf.search.history import (
    HISTORY,
    Evaluation,
    RecordedRow,
    point_key,
    read_history,
    write_history,
)
from atm_dnf.search.objective import OBJECTIVES, max_model_deviation_m, run_metrics
from atm_dnf.search.space import Infeasible, evaluation_scenarios, point_values
from atm_dnf.search.spec import SearchSpec

EVALUATIONS = "evaluations"
"""Batch folder of every evaluation's runs, ``DIR/evaluations/runs/<run id>``."""


def run_specs(executor: cf.Executor, out: Path, specs: Sequence[RunSpec]) -> dict[str, Any]:
    """Run ``specs`` (distinct run ids) through the engine; run id -> its record.

    A run whose worker could not report (a lost Dask worker) is returned as a
    failed record without being published, so running again retries it.
    """
    futures = {executor.submit(run_one, spec, out, run_metrics): spec for spec in specs}
    records: dict[str, Any] = {}
    for future in cf.as_completed(futures):
        spec = futures[future]
        try:
            records[spec.run_id] = future.result()
        except BrokenProcessPool:
            raise  # a worker process died: stop; running again resumes
        except Exception as err:  # the worker could not report
            reason = f"{type(err).__name__}: {err}".replace("\n", " ")
            records[spec.run_id] = {"status": "failed", "reason": reason, "metrics": {}}
    return records


def _number(value: object) -> float:
    """A metric of a record (``"inf"`` and None included) as a float."""
    if value is None:
        return math.nan
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


class Evaluator:
    """Evaluates populations of one search, replaying and recording its history.

    Parameters
    ----------
    spec : SearchSpec
    out : Path
        The search folder.
    executor : Executor
        From :func:`atm_dnf.batch.engine.make_executor`.
    progress : text stream, optional
        Receives one line per batch (default stderr; None = silent).
    """

    def __init__(
        self, spec: SearchSpec, out: Path, executor: cf.Executor, progress: TextIO | None
    ) -> None:
        self.spec = spec
        self.out = out
        self.batch_dir = out / EVALUATIONS
        self.executor = executor
        self.progress = progress
        self.history_path = out / HISTORY
        self.recorded: list[RecordedRow] = read_history(self.history_path)
        self.rows: list[Evaluation] = []
        self.cache: dict[str, Evaluation] = {}
        self.names = [d.name for d in spec.dimensions]
        self.objective = OBJECTIVES[spec.objective]

    def evaluate(
        self, resolver: str, generation: int, points: Sequence[Sequence[float]]
    ) -> list[Evaluation]:
        """Evaluate ``points`` for ``resolver`` as one batch; return them in order."""
        xs = [tuple(float(v) for v in x) for x in points]
        keys = [point_key(resolver, x) for x in xs]
        results: list[Evaluation | None] = [None] * len(xs)
        todo: dict[str, tuple[float, ...]] = {}
        replayed = 0
        for i, (x, key) in enumerate(zip(xs, keys, strict=True)):
            position = len(self.rows) + i
            if position < len(self.recorded):
                results[i] = self._replay(position, resolver, generation, x, key)
                replayed += 1
            elif key in self.cache:
                results[i] = replace(self.cache[key], generation=generation)
            else:
                todo[key] = x
        fresh = self._run(resolver, generation, todo)
        done = [r if r is not None else fresh[k] for r, k in zip(results, keys, strict=True)]
        for row in done:
            self.cache.setdefault(row.key, row)
        self.rows.extend(done)
        if len(self.rows) > len(self.recorded):
            write_history(self.history_path, self.rows, self.names)
        self._report(resolver, generation, replayed, len(todo))
        return done

    def _replay(
        self, position: int, resolver: str, generation: int, x: tuple[float, ...], key: str
    ) -> Evaluation:
        row = self.recorded[position]
        if row.key != key or row.resolver != resolver:
            raise InputError(
                [
                    f"{self.history_path}: row {position + 1}: expected evaluation {key} of "
                    f"{resolver} (this search), got {row.key} of {row.resolver}"
                ]
            )
        return Evaluation(
            resolver,
            generation,
            x,
            key,
            point_values(self.spec, x),
            row.objective,
            row.score,
            row.status,
            row.reason,
            row.run_ids,
        )

    def _run(
        self, resolver: str, generation: int, todo: dict[str, tuple[float, ...]]
    ) -> dict[str, Evaluation]:
        """Run the new points as one batch; key -> evaluation."""
        planned: dict[str, tuple[RunSpec, ...]] = {}
        out: dict[str, Evaluation] = {}
        for key, x in todo.items():
            values = point_values(self.spec, x)
            try:
                scenarios = evaluation_scenarios(self.spec, resolver, x)
            except Infeasible as err:
                reason = str(err).replace("\n", " ")
                out[key] = Evaluation(
                    resolver, generation, x, key, values, math.nan, self.objective.score(math.nan),
                    "infeasible", reason, (),
                )  # fmt: skip
                continue
            planned[key] = tuple(
                RunSpec(
                    run_id(s),
                    s,
                    {
                        "source": self.spec.name,
                        "kind": self.spec.generator,
                        "index": 0,
                        "encounter": s.name,
                        "model": s.simulation.model,
                        "seed": s.simulation.seed,
                        "planner.resolver": resolver,
                    },
                )
                for s in scenarios
            )
        unique = {r.run_id: r for runs in planned.values() for r in runs}
        records = run_specs(self.executor, self.batch_dir, list(unique.values())) if unique else {}
        for key, runs in planned.items():
            x = todo[key]
            ids = tuple(r.run_id for r in runs)
            recs = [records[i] for i in ids]
            value, status = math.nan, "ok"
            reason = "; ".join(str(r.get("reason", "")) for r in recs if r.get("reason"))
            if any(r.get("status") != "ok" for r in recs):
                status = "failed"
            elif self.objective.metric:
                value = _number(recs[0].get("metrics", {}).get(self.objective.metric))
            else:
                value = max_model_deviation_m(
                    final_dir(self.batch_dir, ids[0]), final_dir(self.batch_dir, ids[1])
                )
            if status == "ok" and math.isnan(value):
                status, reason = "failed", reason or "no objective value in the run folder"
            out[key] = Evaluation(
                resolver, generation, x, key, point_values(self.spec, x), value,
                self.objective.score(value), status, reason, ids,
            )  # fmt: skip
        return out

    def best(self, resolver: str) -> Evaluation | None:
        """The worst case found so far for ``resolver`` (lowest score of an ``ok`` evaluation)."""
        ok = [r for r in self.rows if r.resolver == resolver and r.status == "ok"]
        return min(ok, key=lambda r: r.score) if ok else None

    def _report(self, resolver: str, generation: int, replayed: int, ran: int) -> None:
        stream = self.progress
        if stream is None:
            return
        count = sum(1 for r in self.rows if r.resolver == resolver)
        best = self.best(resolver)
        found = "none yet" if best is None else f"{best.objective:.6g} {self.objective.unit}"
        stream.write(
            f"search {resolver}: generation {generation}, {count}/{self.spec.budget} "
            f"evaluations ({ran} run, {replayed} replayed), worst {self.spec.objective} "
            f"so far {found}\n"
        )
        stream.flush()


def default_progress() -> TextIO:
    """The progress stream of the command line."""
    return sys.stderr
