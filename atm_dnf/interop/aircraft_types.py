"""Which aircraft profile in ``aircraft/`` flies a BlueSky aircraft type, and back.

BlueSky names aircraft by ICAO type designator (``B738``, ``A320``, ``C172``).
The table below is the documented mapping (README, "Interoperability");
``atm-dnf import bluesky --profile TYPE=NAME`` adds to it or overrides it.
Protected radii are half the separation minimum BlueSky's conflict detection
uses by default for airliners (5 NM horizontally: 4630 m each), and the
shipped light-aircraft value for the c172p (150 m each, 300 m clearance, about
a near-mid-air-collision distance); they are what the shipped scenarios use.

| BlueSky types | profile | protected radius |
|---|---|---|
| B736, B737, B738, B739, B37M, B38M, B39M | ``737`` | 4630 m |
| A318, A319, A320, A321, A19N, A20N, A21N | ``A320`` | 4630 m |
| C172 | ``c172p`` | 150 m |

Export writes each profile's first type: ``737`` -> ``B737``, ``A320`` ->
``A320``, ``c172p`` -> ``C172``.
"""

from __future__ import annotations

from collections.abc import Mapping

TYPE_TO_PROFILE: Mapping[str, str] = {
    **dict.fromkeys(("B736", "B737", "B738", "B739", "B37M", "B38M", "B39M"), "737"),
    **dict.fromkeys(("A318", "A319", "A320", "A321", "A19N", "A20N", "A21N"), "A320"),
    "C172": "c172p",
}
"""BlueSky (ICAO) type designator -> profile name in ``aircraft/``."""

PROFILE_TO_TYPE: Mapping[str, str] = {"737": "B737", "A320": "A320", "c172p": "C172"}
"""Profile name -> the type designator written to a ``.scn`` file."""

PROTECTED_RADIUS_M: Mapping[str, float] = {"737": 4630.0, "A320": 4630.0, "c172p": 150.0}
"""Profile name -> protected radius [m] given to an imported aircraft."""

DEFAULT_RADIUS_M = 4630.0
"""[m] protected radius of a profile not in :data:`PROTECTED_RADIUS_M` (half of 5 NM)."""


def profile_for_type(actype: str, overrides: Mapping[str, str]) -> str | None:
    """The profile flying BlueSky type ``actype`` (overrides first), or None if unmapped."""
    key = actype.upper()
    upper = {k.upper(): v for k, v in overrides.items()}
    return upper.get(key, TYPE_TO_PROFILE.get(key))


def type_for_profile(profile: str) -> str:
    """The BlueSky type designator written for ``profile`` (the profile name if unlisted)."""
    return PROFILE_TO_TYPE.get(profile, profile.upper())
