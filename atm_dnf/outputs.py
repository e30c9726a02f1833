"""Output folders: who made them, and publishing a new one without mixing or losing data.

Every command that writes a folder (``run``, ``compare``, ``generate``, ``batch``, ``plot
--out``; ``search`` and ``export`` later) goes through :func:`writing`::

    from atm_dnf.outputs import Owner, writing

    with writing(args.out, Owner("export"), overwrite=args.overwrite) as work:
        ...  # write every file into ``work``
    # published: ``args.out`` now holds exactly what was written

Rules (``docs/contracts.md``, "Output folders"):

- A folder atm-dnf made holds the marker :data:`MARKER` (JSON: the command that made it,
  the content hash of its study or spec for resumable folders, the version, the command
  line, the time).
- A target that does not exist, or is an empty folder, is written. A non-empty folder
  without the marker (a *foreign* folder), or one made by another command, or a resumable
  folder of another study (different content hash), is refused with one line
  (:class:`~atm_dnf.errors.InputError`, exit 2) and nothing is touched, unless
  ``overwrite`` is given.
- A non-resumable output (a run folder, a comparison, generated scenarios) is written into a
  staging folder beside the target (same parent, name ``.<name>.atm-dnf-new-<nonce>``) and
  published with renames: the old folder is moved aside, the new one moved in, and only then
  the old one removed, so a reader sees the old folder, no folder, or the new folder, never a
  mixture. The old folder is removed only if atm-dnf made it or ``overwrite`` was given.
- A resumable output (a batch, a search) of the same study is written in place: its parts
  are published one by one by their writer, and an interruption leaves a folder that the
  same command resumes. With ``overwrite`` it is built in the staging folder
  ``.<name>.atm-dnf-new`` (no nonce: running the same command again resumes it there) and
  swapped in at the end.
- An ``OSError`` while writing (disk full, I/O error) discards the staging folder (nothing
  is published, the target is unchanged) and becomes :class:`OutputWriteError` (exit 4, one
  line). An in-place resumable folder keeps what was published.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
import socket
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from atm_dnf import __version__
from atm_dnf.errors import InputError

MARKER = ".atm-dnf.json"
"""File that marks a folder as atm-dnf's own output."""
STAGING_INFIX = ".atm-dnf-new"
OLD_INFIX = ".atm-dnf-old"
EXIT_WRITE_FAILED = 4


class OutputWriteError(Exception):
    """Writing an output folder failed (disk full, I/O error): nothing was published.

    Parameters
    ----------
    line : str
        One line for stderr naming the folder and the cause.
    """

    def __init__(self, line: str) -> None:
        self.line = line.replace("\n", " ")
        super().__init__(self.line)


@dataclass(frozen=True)
class Owner:
    """What makes an output folder: recorded in its marker.

    Attributes
    ----------
    command : str
        The subcommand (``"run"``, ``"batch"``, ...).
    content_hash : str, optional
        Hash of the study or spec the folder holds (resumable folders): a folder resumes
        only the same content.
    source : str, optional
        The study or spec file (for the refusal message).
    argv : tuple of str
        The command line (recorded, not compared).
    """

    command: str
    content_hash: str | None = None
    source: str | None = None
    argv: tuple[str, ...] = field(default_factory=lambda: tuple(sys.argv))

    def marker(self) -> dict[str, Any]:
        """The marker's JSON contents."""
        return {
            "made_by": "atm-dnf",
            "version": __version__,
            "command": self.command,
            "content_hash": self.content_hash,
            "source": self.source,
            "argv": list(self.argv),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "host": socket.gethostname(),
            "pid": os.getpid(),
        }


def content_hash(text: str | bytes) -> str:
    """SHA-256 hex digest of ``text`` (UTF-8 for str)."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    return hashlib.sha256(data).hexdigest()


def read_marker(folder: str | Path) -> dict[str, Any] | None:
    """The marker of ``folder``, or None if it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("made_by") == "atm-dnf" else None


def write_marker(folder: str | Path, owner: Owner) -> Path:
    """Write ``owner``'s marker into ``folder`` (which must exist)."""
    path = Path(folder) / MARKER
    path.write_text(json.dumps(owner.marker(), indent=2), encoding="utf-8")
    return path


@dataclass(frozen=True)
class Plan:
    """How one output folder will be written.

    Attributes
    ----------
    target : Path
        The folder the user named.
    work : Path
        Where to write now (``target`` itself when resuming or writing a new resumable
        folder in place, else a staging folder beside it).
    mode : str
        ``"new"`` (target absent or empty), ``"resume"`` (own resumable folder, same
        content), ``"replace"`` (an existing folder replaced at publication).
    existed : bool
        The target existed (possibly empty) before.
    """

    target: Path
    work: Path
    mode: str
    existed: bool = False

    @property
    def in_place(self) -> bool:
        """Whether the work happens in the target itself."""
        return self.work == self.target


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _check_writable(target: Path) -> None:
    """One-line InputError if ``target`` cannot be created or written."""
    probe = target
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise InputError([f"{target}: --out: expected a folder path, but {probe} is a file"])
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError([f"{target}: --out: cannot write there ({probe} is not writable)"])


def _refusal(target: Path, why: str) -> InputError:
    return InputError(
        [
            f"{target}: --out: {why}; nothing was changed (choose another folder, or pass "
            "--overwrite to replace it)"
        ]
    )


def _pid_alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_staging(target: Path) -> int:
    """Remove staging folders beside ``target`` left by dead atm-dnf processes; return how many.

    Only folders named ``.<name>.atm-dnf-new-*`` or ``.<name>.atm-dnf-old-*`` that hold
    atm-dnf's marker, made on this host by a process that no longer runs, are removed.
    """
    target = target.resolve()
    parent = target.parent
    if not parent.is_dir():
        return 0
    removed = 0
    host = socket.gethostname()
    for prefix in (f".{target.name}{STAGING_INFIX}-", f".{target.name}{OLD_INFIX}-"):
        for p in parent.glob(prefix + "*"):
            marker = read_marker(p)
            if p.is_dir() and marker and marker.get("host") == host:
                if not _pid_alive(marker.get("pid")):
                    shutil.rmtree(p, ignore_errors=True)
                    removed += 1
    return removed


def plan(
    target: str | Path,
    owner: Owner,
    *,
    overwrite: bool = False,
    resumable: bool = False,
    own: bool = False,
) -> Plan:
    """Decide how ``target`` will be written; refuse (InputError, exit 2) before touching it.

    Parameters
    ----------
    target : path
        The folder the user named (``--out``).
    owner : Owner
        What will make it.
    overwrite : bool
        Replace a folder that would otherwise be refused.
    resumable : bool
        The output is resumable (batch, search): an own folder with the same content hash
        is resumed in place.
    own : bool
        The caller knows the target is atm-dnf's own even without a marker (``plot``: the
        ``plots/`` folder inside a run folder).

    Returns
    -------
    Plan
        Nothing is created yet: :func:`start` does that.
    """
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise InputError([f"{target}: --out: expected a folder, got an existing file"])
    _check_writable(target)
    real = target.resolve()
    staging = real.parent / f".{real.name}{STAGING_INFIX}-{uuid.uuid4().hex[:8]}"
    if resumable:
        staging = real.parent / f".{real.name}{STAGING_INFIX}"
    if not target.exists() or not _entries(target):
        return Plan(target, target if resumable else staging, "new", target.exists())
    marker = read_marker(target)
    if not overwrite and not own:
        if marker is None:
            entries = _entries(target)
            shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
            raise _refusal(target, f"the folder is not empty ({shown}) and atm-dnf did not make it")
        if marker.get("command") != owner.command:
            raise _refusal(
                target, f"the folder holds the output of `atm-dnf {marker.get('command')}`"
            )
        if resumable and marker.get("content_hash") != owner.content_hash:
            raise _refusal(
                target,
                f"the folder holds another study ({marker.get('source')}, content hash "
                f"{str(marker.get('content_hash'))[:12]}), not {owner.source} "
                f"({str(owner.content_hash)[:12]})",
            )
    if resumable and not overwrite and marker is not None:
        return Plan(target, target, "resume", True)
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise InputError([f"{target}: --out: cannot replace the current folder or one above it"])
    return Plan(target, staging, "replace", True)


def start(p: Plan, owner: Owner) -> None:
    """Create the work folder with the marker (kept as it is when resuming)."""
    clean_staging(p.target)
    if p.mode == "resume":
        return
    if not p.in_place and p.work.is_dir():
        marker = read_marker(p.work)
        if marker is not None and marker.get("content_hash") == owner.content_hash:
            return  # an interrupted --overwrite of the same study: resume in the staging folder
        shutil.rmtree(p.work)  # only ever our own staging name
    p.work.mkdir(parents=True, exist_ok=True)
    write_marker(p.work, owner)


def publish(p: Plan) -> Path:
    """Move the work folder to the target (swap with renames); return the target."""
    if p.in_place:
        return p.target
    target = p.target
    if target.is_dir() and _entries(target):
        real = target.resolve()
        old = real.parent / f".{real.name}{OLD_INFIX}-{uuid.uuid4().hex[:8]}"
        os.rename(target, old)
        try:
            os.rename(p.work, target)
        except OSError:
            os.rename(old, target)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        if target.is_dir():
            target.rmdir()  # empty
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(p.work, target)
    return target


def discard(p: Plan) -> None:
    """Remove the staging folder (never the target)."""
    if not p.in_place:
        shutil.rmtree(p.work, ignore_errors=True)


def _remove_new(p: Plan) -> None:
    """Undo :func:`start` of a new in-place folder (keep a folder the user made empty)."""
    if p.existed:
        (p.work / MARKER).unlink(missing_ok=True)
    else:
        shutil.rmtree(p.work, ignore_errors=True)


def describe_os_error(err: OSError) -> str:
    """``No space left on device: states.csv``-style cause of a write failure."""
    text = os.strerror(err.errno) if err.errno else str(err)
    name = Path(err.filename).name if err.filename else ""
    return f"{text}: {name}" if name else text


@contextmanager
def writing(
    target: str | Path,
    owner: Owner,
    *,
    overwrite: bool = False,
    resumable: bool = False,
    own: bool = False,
) -> Iterator[Path]:
    """Plan, start, yield the folder to write into, publish on success.

    Parameters
    ----------
    target, owner, overwrite, resumable, own
        As :func:`plan`.

    Yields
    ------
    Path
        The work folder. Write every file there; the target is published when the block
        ends without an exception.

    Raises
    ------
    InputError
        The target is refused (before anything is touched).
    OutputWriteError
        An ``OSError`` while writing: the staging folder is discarded, nothing published.
    """
    p = plan(target, owner, overwrite=overwrite, resumable=resumable, own=own)
    try:
        start(p, owner)
    except OSError as err:
        raise OutputWriteError(
            f"{p.target}: could not create the output folder ({describe_os_error(err)})"
        ) from None
    try:
        yield p.work
        publish(p)
    except OSError as err:
        if p.in_place:
            where = f"{p.target} keeps what was published; the same command resumes it"
        elif resumable:
            where = f"nothing was published, {p.target} is unchanged; the same command resumes"
        else:
            discard(p)
            where = f"nothing was published, {p.target} is unchanged"
        raise OutputWriteError(
            f"{p.target}: could not write the output ({describe_os_error(err)}); {where}"
        ) from None
    except InputError:
        if p.mode == "new" and p.in_place:  # refused before any work: leave nothing
            _remove_new(p)
        else:
            discard(p)
        raise
    except BaseException:
        if not resumable:
            discard(p)  # a run interrupted: nothing half-written is published
        raise
