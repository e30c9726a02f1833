"""A private, side-effect-free copy of JSBSim's packaged aircraft.

Some packaged aircraft act on the outside world when loaded: the 737 opens TCP
port 5137 and UDP 5139 (so a second 737 in the same process cannot bind), c172x
writes a CSV file into the working directory, and ``disable_output()`` stops
neither. This module writes a copy of one aircraft's XML with every top-level
``<input>`` and ``<output>`` element removed into a temporary folder owned by
the caller, and loads it with the engine and systems folders pointing at the
packaged ones. Nothing is written anywhere else and no socket is opened.

Where it sits: :mod:`atm_dnf.dynamics.jsbsim_fdm` creates one
:class:`PrivateModels` per flight model and loads every aircraft from it.
"""

from __future__ import annotations

import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import jsbsim

from atm_dnf.dynamics.jsbsim_autopilot import install_autopilot_system

#: Top-level elements of an ``<fdm_config>`` that talk to the outside world.
SIDE_EFFECT_ELEMENTS = ("input", "output")


def packaged_root() -> Path:
    """The JSBSim data folder shipped in the wheel (``aircraft/``, ``engine/``, ``systems/``)."""
    return Path(jsbsim.get_default_root_dir())


def strip_side_effects(source: Path, destination: Path, with_autopilot: bool = False) -> list[str]:
    """Copy an aircraft XML without its top-level ``<input>``/``<output>`` elements.

    Parameters
    ----------
    source : Path
        The packaged ``<model>.xml``.
    destination : Path
        Where the cleaned copy is written.
    with_autopilot : bool
        Also install the autopilot system (:mod:`atm_dnf.dynamics.jsbsim_autopilot`).

    Returns
    -------
    list of str
        The removed elements, e.g. ``["input port=5137", "output name=x.csv"]``.
    """
    tree = ET.parse(source)
    root = tree.getroot()
    removed = []
    for child in list(root):
        if child.tag in SIDE_EFFECT_ELEMENTS:
            attrs = " ".join(f"{k}={v}" for k, v in sorted(child.attrib.items()))
            removed.append(f"{child.tag} {attrs}".strip())
            root.remove(child)
    destination.parent.mkdir(parents=True, exist_ok=True)
    if with_autopilot:
        install_autopilot_system(root, destination.parent)
    tree.write(destination, encoding="utf-8", xml_declaration=True)
    return removed


class PrivateModels:
    """A temporary folder of cleaned aircraft models, removed by :meth:`close`.

    Parameters
    ----------
    parent_dir : Path or None
        Where the temporary folder is created (default: the system temp dir,
        never the working directory).
    with_autopilot : bool
        Install the autopilot system into every copy; False: the aircraft as
        JSBSim ships them (less their side effects).
    """

    def __init__(self, parent_dir: Path | None = None, *, with_autopilot: bool = False) -> None:
        self.with_autopilot = with_autopilot
        self._tmp = Path(tempfile.mkdtemp(prefix="atm_dnf_jsbsim_", dir=parent_dir))
        self.aircraft_path = self._tmp / "aircraft"
        self.aircraft_path.mkdir()
        self.removed: dict[str, list[str]] = {}

    @property
    def engine_path(self) -> Path:
        """The packaged engine folder."""
        return packaged_root() / "engine"

    @property
    def systems_path(self) -> Path:
        """The packaged systems folder."""
        return packaged_root() / "systems"

    def prepare(self, model: str) -> Path:
        """Make the cleaned copy of ``model`` (once) and return its folder.

        Raises
        ------
        FileNotFoundError
            If JSBSim ships no aircraft of that name.
        """
        target_dir = self.aircraft_path / model
        if model in self.removed:
            return target_dir
        source_dir = packaged_root() / "aircraft" / model
        source = source_dir / f"{model}.xml"
        if not source.is_file():
            raise FileNotFoundError(f"JSBSim ships no aircraft model {model!r} ({source})")
        target_dir.mkdir(parents=True, exist_ok=True)
        # Other files of the folder (reset files, sub-files referenced by name) are copied as is.
        for item in source_dir.iterdir():
            if item.is_file() and item.name != source.name:
                shutil.copy2(item, target_dir / item.name)
        self.removed[model] = strip_side_effects(
            source, target_dir / source.name, self.with_autopilot
        )
        return target_dir

    def close(self) -> None:
        """Delete the temporary folder (idempotent)."""
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> PrivateModels:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
