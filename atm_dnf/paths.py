"""Where the data folders (``aircraft/``, ``scenarios/``) are.

In a checkout they sit beside the packages; in an installed wheel they are
shipped as ``atm_dnf/_data/``. Nothing here reads environment variables.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder ``name`` (``"aircraft"`` or ``"scenarios"``) of this installation."""
    checkout = _PACKAGE_DIR.parent / name
    if checkout.is_dir():
        return checkout
    return _PACKAGE_DIR / "_data" / name


def aircraft_dir() -> Path:
    """Folder of the aircraft profiles (``<name>.toml``)."""
    return data_dir("aircraft")


def scenarios_dir() -> Path:
    """Folder of the shipped scenarios."""
    return data_dir("scenarios")
