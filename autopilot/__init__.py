"""Control laws that fly the planner's (u, omega) targets on a fixed-wing aircraft.

Pure Python (``math`` and the standard library only): no JSBSim, no
``atm_dnf``. The JSBSim flight model reads the airframe state, calls
:meth:`Autopilot.update` and writes the returned normalised commands.
"""

from autopilot.autopilot import Autopilot, AutopilotDiagnostics
from autopilot.types import (
    AirframeState,
    AutopilotGains,
    AutopilotLimits,
    SurfaceCommands,
    Targets,
    TrimPoint,
)

__all__ = [
    "AirframeState",
    "Autopilot",
    "AutopilotDiagnostics",
    "AutopilotGains",
    "AutopilotLimits",
    "SurfaceCommands",
    "Targets",
    "TrimPoint",
]
