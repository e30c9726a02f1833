"""Claim the search folder: refuse what atm-dnf search did not make, resume only the same search.

One function, :func:`claim_search_folder`, to be repointed to the shared
output-folder module (ownership markers, content hash) when the study
engine gets one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from atm_dnf.errors import InputError
from atm_dnf.search.spec import SearchSpec

MARKER = "search_marker.json"
"""Ownership marker of a search folder: the tool, the spec file and the spec's content hash."""


def claim_search_folder(out: Path, spec: SearchSpec) -> bool:
    """Make ``out`` this search's folder; True when it resumes an earlier run of it.

    Parameters
    ----------
    out : Path
        ``--out``: missing, empty, or a folder of this same search.
    spec : SearchSpec

    Raises
    ------
    InputError
        ``out`` is a file, a non-empty folder without the marker (never
        written into), or the folder of another search (another content hash).
    """
    if out.exists() and not out.is_dir():
        raise InputError([f"{out}: --out: expected a folder, got an existing file"])
    marker = out / MARKER
    if out.is_dir() and any(out.iterdir()):
        try:
            owner = json.loads(marker.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise InputError(
                [
                    f"{out}: --out: expected an empty folder or one made by atm-dnf search, "
                    "got a non-empty folder without search_marker.json (left untouched)"
                ]
            ) from None
        if owner.get("spec_hash") != spec.content_hash:
            raise InputError(
                [
                    f"{out}: --out: expected the folder of this search (spec hash "
                    f"{spec.content_hash}), got that of another search (spec hash "
                    f"{owner.get('spec_hash')}, {owner.get('spec')}); use another --out"
                ]
            )
        return True
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(
        {"tool": "atm-dnf search", "spec": str(spec.path), "spec_hash": spec.content_hash},
        indent=2,
    )
    tmp = out / (MARKER + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, marker)
    return False
