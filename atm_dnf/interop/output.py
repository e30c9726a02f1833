"""Writing an exported or imported file without overwriting what atm-dnf did not make.

A file is written when the path is free or holds a file this package wrote
before (its first 2000 characters carry the writer's marker); anything else
is refused with one line, exit 2. The text goes to a temporary file beside
the target first and is renamed over it, so a target is never half written.
"""

from __future__ import annotations

import os
from pathlib import Path

from atm_dnf.errors import InputError


def write_text_safely(path: Path, text: str, marker: str, what: str) -> Path:
    """Write ``text`` to ``path`` unless an existing file there lacks ``marker``.

    Parameters
    ----------
    path : Path
        Target file (parents are created).
    text : str
        Contents (UTF-8).
    marker : str
        A string every file of this kind written by atm-dnf carries near its start.
    what : str
        The option naming the target in messages (``--out``).
    """
    if path.exists():
        if path.is_dir():
            raise InputError([f"{path}: {what}: expected a file path, got a folder"])
        try:
            head = path.read_text(encoding="utf-8", errors="replace")[:2000]
        except OSError as err:
            raise InputError(
                [f"{path}: {what}: expected a writable file, got {err.strerror}"]
            ) from None
        if marker not in head:
            raise InputError(
                [
                    f"{path}: {what}: expected a new file or one atm-dnf wrote, got an existing "
                    "file that atm-dnf did not make (not overwritten)"
                ]
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}")
    temporary.write_text(text, encoding="utf-8")
    temporary.replace(path)
    return path
