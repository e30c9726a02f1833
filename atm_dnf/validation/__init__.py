"""The one way user input is checked: a problem collector, rules, and dataclass tables.

Every file a user writes (scenarios, studies, generator parameters, aircraft
profiles; search specs later) is checked with these three modules and
nothing else:

* :mod:`atm_dnf.validation.problems`: :class:`Problems`, the collector of the
  lines ``FILE: key: expected ..., got ...`` (and of warnings);
* :mod:`atm_dnf.validation.rules`: :class:`Rule` (bounds, choices) on top of
  what a dataclass type hint says, and the checks of one value;
* :mod:`atm_dnf.validation.tables`: a TOML table checked field by field
  against a frozen dataclass (unknown keys, missing keys, units of angles),
  then built into it.

This package is the bottom layer: it imports only :mod:`atm_dnf.errors`.
"""
