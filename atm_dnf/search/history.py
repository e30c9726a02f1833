"""``search_history.csv``: one row per evaluation, rewritten atomically after each batch.

Columns: ``evaluation`` (1-based, per resolver), ``resolver``, ``generation``,
``key`` (:func:`point_key`), one column per searched parameter (its value;
a categorical one by its choice), ``objective`` (the value, empty when the
evaluation has none), ``score`` (what the optimiser minimised), ``status``
(``ok``, ``failed`` = the run failed while simulating, ``infeasible`` = no
encounter at that point), ``reason`` and ``run_ids`` (``;``-separated run
folders under ``evaluations/runs``). Numbers are written with ``repr`` so
that reading them back gives the same floats bit for bit: a resumed search
replays the recorded scores exactly.
"""

from __future__ import annotations

import csv
import hashlib
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

HISTORY = "search_history.csv"
FIXED_COLUMNS = ("evaluation", "resolver", "generation", "key")
RESULT_COLUMNS = ("objective", "score", "status", "reason", "run_ids")


@dataclass(frozen=True)
class Evaluation:
    """One evaluated point.

    Attributes
    ----------
    resolver : str
    generation : int
        Batch index (0 = the initial population).
    x : tuple of float
        The point, one coordinate per dimension.
    key : str
    values : dict
        Dimension name -> value (the history cells).
    objective : float
        NaN when the evaluation has no value.
    score : float
    status, reason : str
    run_ids : tuple of str
    """

    resolver: str
    generation: int
    x: tuple[float, ...]
    key: str
    values: dict[str, object]
    objective: float
    score: float
    status: str
    reason: str
    run_ids: tuple[str, ...]


def point_key(resolver: str, x: Sequence[float]) -> str:
    """Cache key of a point: SHA-256 of the resolver and the exact coordinates (16 hex digits)."""
    text = resolver + ":" + ",".join(float(v).hex() for v in x)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:16]


def _cell(value: object) -> str:
    if isinstance(value, float):
        return "" if value != value else repr(value)
    return str(value)


def history_columns(names: Sequence[str]) -> list[str]:
    """The header of a history with these searched parameters."""
    return [*FIXED_COLUMNS, *names, *RESULT_COLUMNS]


def history_text(rows: Sequence[Evaluation], names: Sequence[str]) -> str:
    """The CSV text of the evaluations (evaluation numbers counted per resolver)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(history_columns(names))
    counts: dict[str, int] = {}
    for row in rows:
        counts[row.resolver] = counts.get(row.resolver, 0) + 1
        writer.writerow(
            [
                counts[row.resolver],
                row.resolver,
                row.generation,
                row.key,
                *(_cell(row.values[n]) for n in names),
                _cell(row.objective),
                _cell(row.score),
                row.status,
                row.reason,
                ";".join(row.run_ids),
            ]
        )
    return buffer.getvalue()


def write_history(path: Path, rows: Sequence[Evaluation], names: Sequence[str]) -> None:
    """Write the whole history to ``path`` atomically (a temporary file, then ``os.replace``)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(history_text(rows, names), encoding="utf-8")
    os.replace(tmp, path)


@dataclass(frozen=True)
class RecordedRow:
    """A history row read back: what a resumed search replays."""

    resolver: str
    key: str
    objective: float
    score: float
    status: str
    reason: str
    run_ids: tuple[str, ...]


def read_history(path: Path) -> list[RecordedRow]:
    """The rows of an existing history, in order ([] when there is none)."""
    if not path.is_file():
        return []
    with path.open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    return [
        RecordedRow(
            resolver=r["resolver"],
            key=r["key"],
            objective=float(r["objective"]) if r["objective"] else float("nan"),
            score=float(r["score"]),
            status=r["status"],
            reason=r["reason"],
            run_ids=tuple(i for i in r["run_ids"].split(";") if i),
        )
        for r in rows
    ]
