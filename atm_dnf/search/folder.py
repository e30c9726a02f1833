"""Claim the search folder through :mod:`atm_dnf.outputs`: refuse what atm-dnf did not make,
resume only the same search (the spec's content hash in the folder's ``.atm-dnf.json``).
"""

from __future__ import annotations

from pathlib import Path

from atm_dnf.errors import InputError
from atm_dnf.outputs import Owner, plan, start
from atm_dnf.search.spec import SearchSpec


def claim_search_folder(out: Path, spec: SearchSpec) -> bool:
    """Make ``out`` this search's folder; True when it resumes an earlier run of it.

    A search writes in place (every evaluation is published atomically and the history is
    rewritten atomically after each batch), so it is resumable like a batch folder.

    Parameters
    ----------
    out : Path
        ``--out``: missing, empty, or a folder of this same search.
    spec : SearchSpec

    Raises
    ------
    InputError
        ``out`` is a file, a non-empty folder atm-dnf did not make (left untouched), the
        output of another command, or the folder of another search (another content hash).
    """
    owner = Owner("search", spec.content_hash, str(spec.path))
    try:
        claim = plan(out, owner, resumable=True)
    except InputError as err:  # search has no --overwrite: point to another folder instead
        hint = "pass --overwrite to replace it"
        lines = [line.replace(hint, "use another --out") for line in err.problems]
        raise InputError(lines) from None
    start(claim, owner)
    return claim.mode == "resume"
