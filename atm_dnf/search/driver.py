"""``atm-dnf search``: claim the folder, search every resolver, write the outputs.

Resuming is running the same command again: the folder's marker must name
the same spec (content hash), the history's evaluations are replayed without
running, half-finished batches finish only their missing runs, and the
search goes on from where it stopped, ending with the same history as an
uninterrupted search.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from atm_dnf.batch.engine import clean_stale, make_executor
from atm_dnf.search.evaluate import Evaluator
from atm_dnf.search.folder import claim_search_folder
from atm_dnf.search.history import Evaluation
from atm_dnf.search.optimiser import search_resolver
from atm_dnf.search.outputs import CONVERGENCE, plot_convergence, write_summary, write_worst_case
from atm_dnf.search.spec import SearchSpec


@dataclass(frozen=True)
class SearchOutcome:
    """What a finished search found.

    Attributes
    ----------
    out : Path
    resumed : bool
        The folder held an earlier, interrupted run of this search.
    rows : list of Evaluation
        The history, in order.
    worst : dict
        Resolver -> its worst evaluation (None if none completed).
    reproductions : dict
        Resolver -> the rerun of its worst case (see
        :func:`atm_dnf.search.outputs.write_worst_case`).
    """

    out: Path
    resumed: bool
    rows: list[Evaluation]
    worst: dict[str, Evaluation | None]
    reproductions: dict[str, dict[str, Any]]

    @property
    def reproduced(self) -> bool:
        """Every worst case's rerun gave exactly the recorded objective."""
        return all(bool(r.get("reproduced")) for r in self.reproductions.values())


def run_search(
    spec: SearchSpec,
    out: Path,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: TextIO | None = None,
    figures: bool = True,
) -> SearchOutcome:
    """Search every resolver of ``spec`` into ``out`` (see the module docstring).

    Parameters
    ----------
    spec : SearchSpec
    out : Path
        The search folder (missing, empty, or this search's).
    jobs : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str, optional
        Dask scheduler address: evaluate on that cluster.
    progress : text stream, optional
        One line per batch with the worst value so far (None = silent).
    figures : bool
        Draw the convergence figure and the worst cases' plots.

    Raises
    ------
    InputError
        ``out`` is not this search's folder, or its history is another search's.
    """
    out = out.resolve()  # workers of a cluster do not share our working directory
    resumed = claim_search_folder(out, spec)
    evaluator: Evaluator
    with make_executor(max(1, jobs), scheduler) as executor:
        evaluator = Evaluator(spec, out, executor, progress)
        if evaluator.batch_dir.is_dir():
            clean_stale(evaluator.batch_dir)
        for resolver in spec.resolvers:
            search_resolver(spec, resolver, evaluator)
    worst = {r: evaluator.best(r) for r in spec.resolvers}
    reproductions = {}
    for resolver, best in worst.items():
        if best is not None:
            reproductions[resolver] = write_worst_case(spec, out, best, plots=figures)
    write_summary(spec, out, evaluator.rows, worst, reproductions)
    if figures:
        plot_convergence(spec, evaluator.rows, out / CONVERGENCE)
    return SearchOutcome(out, resumed, evaluator.rows, worst, reproductions)
