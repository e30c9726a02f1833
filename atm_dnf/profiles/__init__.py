"""Aircraft profiles (``aircraft/<name>.toml``): JSBSim model, envelope, failure limits, gains.

Its own package below the scenario layer: it knows airframes, not
scenarios (it imports :mod:`atm_dnf.validation`, :mod:`atm_dnf.state` and
:mod:`autopilot`, never :mod:`atm_dnf.scenario`). The scenario layer checks
each agent's ``aircraft`` against it (:mod:`atm_dnf.scenario.consistency`)
and maps agents to profiles (:mod:`atm_dnf.scenario.aircraft`).

* :mod:`atm_dnf.profiles.model`: the profile dataclasses and JSBSim's frame
  rate :data:`~atm_dnf.profiles.model.JSBSIM_HZ` (declared once, here);
* :mod:`atm_dnf.profiles.loader`: :func:`load_profile` and the file format.
"""

from atm_dnf.profiles.loader import (
    envelope_of_profiles,
    load_profile,
    parse_profile,
    resolve_profile_path,
)
from atm_dnf.profiles.model import (
    G_MPS2,
    JSBSIM_HZ,
    AircraftProfile,
    EnvelopeSpec,
    FailureLimits,
)

__all__ = [
    "G_MPS2",
    "JSBSIM_HZ",
    "AircraftProfile",
    "EnvelopeSpec",
    "FailureLimits",
    "envelope_of_profiles",
    "load_profile",
    "parse_profile",
    "resolve_profile_path",
]
