"""One JSBSim aircraft: load from the private model copy, trim, read, write, step.

Where it sits: :class:`~atm_dnf.dynamics.jsbsim_model.JSBSimModel` owns N of
these. Everything here is in JSBSim's own units except what :meth:`read`
and :meth:`trim` return: the trim result is SI (through :mod:`atm_dnf.units`), and
:meth:`JSBSimAircraft.read` returns an :class:`FdmSample`, whose fields are named
with their units. Every property used is checked
once with ``hasNode`` after loading (a misspelt write would otherwise be
accepted silently) and then accessed through cached property nodes (20-40 %
faster than ``fdm[path]``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import jsbsim

from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels
from atm_dnf.profiles.model import JSBSIM_HZ  # JSBSim's physics rate [Hz], declared once there
from atm_dnf.units import ft_to_m, m_to_ft, mps_to_kt


class FdmSample(NamedTuple):
    """One FDM's state, read by :meth:`JSBSimAircraft.read` (JSBSim's units, named in
    each field; the property of each field is in :data:`SAMPLE_PROPERTIES`).

    A tuple, so that building one per aircraft per step costs one allocation and
    ``sum(sample)`` tests every value for NaN and infinity at once; read it by name.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    agl_ft: float
    airspeed_fps: float
    gamma_rad: float
    course_rad: float
    bank_rad: float
    pitch_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    alpha_rad: float
    beta_rad: float


#: FdmSample field -> the JSBSim property it is read from.
SAMPLE_PROPERTIES: dict[str, str] = {
    "lat_deg": "position/lat-geod-deg",
    "lon_deg": "position/long-gc-deg",
    "alt_m": "position/h-sl-meters",
    "agl_ft": "position/h-agl-ft",
    "airspeed_fps": "velocities/vt-fps",  # true airspeed
    "gamma_rad": "flight-path/gamma-rad",
    "course_rad": "flight-path/psi-gt-rad",  # course over ground, [0, 2 pi)
    "bank_rad": "attitude/phi-rad",
    "pitch_rad": "attitude/theta-rad",
    "p_radps": "velocities/p-rad_sec",
    "q_radps": "velocities/q-rad_sec",
    "r_radps": "velocities/r-rad_sec",
    "alpha_rad": "aero/alpha-rad",
    "beta_rad": "aero/beta-rad",
}
if tuple(SAMPLE_PROPERTIES) != FdmSample._fields:  # one table: a field without a property fails
    raise RuntimeError("SAMPLE_PROPERTIES must name FdmSample's fields, in their order")

_new_sample = tuple.__new__  # FdmSample._make without its method lookups

#: The properties behind an FdmSample, in its field order.
READ_PROPERTIES = tuple(SAMPLE_PROPERTIES.values())

#: Initial-condition and trim properties (written once).
IC_PROPERTIES = (
    "ic/lat-geod-deg",
    "ic/long-gc-deg",
    "ic/h-sl-ft",
    "ic/vt-kts",
    "ic/psi-true-deg",
    "ic/gamma-deg",
    "ic/phi-deg",
    "propulsion/set-running",
    "simulation/do_simple_trim",
    "fcs/pitch-trim-cmd-norm",
    "fcs/roll-trim-cmd-norm",
    "fcs/yaw-trim-cmd-norm",
    "attitude/psi-rad",
)

#: Control properties written by the autopilot.
WRITE_PROPERTIES = (
    "fcs/elevator-cmd-norm",
    "fcs/aileron-cmd-norm",
    "fcs/rudder-cmd-norm",
)


class ModelSetupError(RuntimeError):
    """The JSBSim model could not be loaded or lacks a property (names the aircraft)."""


class TrimError(RuntimeError):
    """JSBSim could not trim the aircraft at the requested condition."""


def sample_of(values: Sequence[float]) -> FdmSample:
    """The FdmSample of one aircraft's values in :data:`READ_PROPERTIES` order."""
    return _new_sample(FdmSample, values)


def _node(pm: jsbsim.FGPropertyManager, path: str, model: str) -> jsbsim.FGPropertyNode:
    """The property node at ``path`` (checked to exist)."""
    node = pm.get_node(path)
    if node is None:
        raise ModelSetupError(f"JSBSim aircraft {model!r} lacks property {path}")
    return node


class _TrimLogger(jsbsim.FGLogger):
    """Collects JSBSim's log records instead of printing them.

    Trim messages ignore ``debug_lvl``; they are kept here so a trim failure can
    say why (``"udot doesn't appear to be trimmable"``).
    """

    def __init__(self) -> None:
        super().__init__()
        self._parts: list[str] = []
        self.records: list[str] = []

    def set_level(self, level: jsbsim.LogLevel) -> None:
        self._parts = []

    def file_location(self, filename: str, line: int) -> None:
        pass

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format: jsbsim.LogFormat) -> None:
        pass

    def flush(self) -> None:
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            self.records.append(text)
            del self.records[:-50]


def quiet_jsbsim() -> _TrimLogger:
    """Silence JSBSim in this thread (banner and trim messages) and return the collector."""
    jsbsim.FGJSBBase().debug_lvl = 0
    logger = _TrimLogger()
    jsbsim.set_logger(logger)
    return logger


@dataclass(frozen=True)
class TrimRequest:
    """Where and how to start one aircraft.

    Attributes
    ----------
    lat_deg, lon_deg : float
        Geodetic position [deg].
    alt_m : float
        Altitude above sea level [m].
    airspeed_mps : float
        True airspeed [m/s].
    course_rad, gamma_rad : float
        Course and flight-path angle of the velocity [rad].
    """

    lat_deg: float
    lon_deg: float
    alt_m: float
    airspeed_mps: float
    course_rad: float
    gamma_rad: float


@dataclass(frozen=True)
class TrimResult:
    """The trimmed controls and attitude.

    Attributes
    ----------
    throttle, pitch_trim, aileron, rudder : float
        Normalised controls after the trim.
    alpha_rad, theta_rad, gamma_rad : float
        Angle of attack, pitch and flight-path angle.
    airspeed_mps : float
        True airspeed reached.
    """

    throttle: float
    pitch_trim: float
    aileron: float
    rudder: float
    alpha_rad: float
    theta_rad: float
    gamma_rad: float
    airspeed_mps: float


class JSBSimAircraft:
    """A single FGFDMExec flying one aircraft at 120 Hz.

    Parameters
    ----------
    models : PrivateModels
        The side-effect-free model folder.
    model : str
        JSBSim model name (``"c172p"``, ``"737"``, ``"A320"``).
    piston : bool
        Set mixture and propeller advance to full (piston engines).
    retract_gear : bool
        Retract the landing gear before the trim (airliners).
    """

    def __init__(
        self, models: PrivateModels, model: str, *, piston: bool, retract_gear: bool
    ) -> None:
        self.model = model
        self.piston = piston
        self.retract_gear = retract_gear
        models.prepare(model)
        fdm = jsbsim.FGFDMExec(str(models.aircraft_path.parent))
        fdm.set_debug_level(0)
        ok = fdm.load_model_with_paths(
            model, str(models.aircraft_path), str(models.engine_path), str(models.systems_path)
        )
        if not ok:
            raise ModelSetupError(f"JSBSim could not load aircraft model {model!r}")
        fdm.set_dt(1.0 / JSBSIM_HZ)
        self.fdm = fdm
        self.n_engines = int(fdm.get_propulsion().get_num_engines())
        throttles = tuple(f"fcs/throttle-cmd-norm[{i}]" for i in range(self.n_engines))
        extra: tuple[str, ...] = ()
        if piston:
            extra += tuple(f"fcs/mixture-cmd-norm[{i}]" for i in range(self.n_engines))
            extra += tuple(f"fcs/advance-cmd-norm[{i}]" for i in range(self.n_engines))
        if retract_gear:
            extra += ("gear/gear-cmd-norm",)
        pm = fdm.get_property_manager()
        needed = READ_PROPERTIES + IC_PROPERTIES + WRITE_PROPERTIES + throttles + extra
        missing = [p for p in needed if not pm.hasNode(p)]
        if missing:
            raise ModelSetupError(
                f"JSBSim aircraft {model!r} lacks properties: {', '.join(missing)}"
            )
        #: Cached getters of :data:`READ_PROPERTIES`, in FdmSample's field order.
        self.getters = [_node(pm, p, model).get_double_value for p in READ_PROPERTIES]
        self._elevator = _node(pm, "fcs/elevator-cmd-norm", model).set_double_value
        self._aileron = _node(pm, "fcs/aileron-cmd-norm", model).set_double_value
        self._rudder = _node(pm, "fcs/rudder-cmd-norm", model).set_double_value
        self._throttles = [_node(pm, p, model).set_double_value for p in throttles]
        #: The cached setters of elevator, aileron, rudder and every engine's throttle ...
        self.command_setters = (self._elevator, self._aileron, self._rudder, *self._throttles)
        #: ... and the column of (elevator, aileron, rudder, throttle) each one writes.
        self.command_columns = (0, 1, 2) + (3,) * self.n_engines
        self._extra = extra
        self.run = fdm.run

    def trim(self, request: TrimRequest) -> TrimResult:
        """Set the initial conditions (in JSBSim's required order) and trim.

        Raises
        ------
        TrimError
            If JSBSim's trim fails or the model's sub-system initialisation fails.
        """
        fdm = self.fdm
        fdm["ic/lat-geod-deg"] = request.lat_deg
        fdm["ic/long-gc-deg"] = request.lon_deg
        fdm["ic/h-sl-ft"] = m_to_ft(request.alt_m)
        fdm["ic/vt-kts"] = mps_to_kt(request.airspeed_mps)
        fdm["ic/psi-true-deg"] = math.degrees(request.course_rad)
        fdm["ic/gamma-deg"] = math.degrees(request.gamma_rad)
        if not fdm.run_ic():
            raise TrimError(f"{self.model}: run_ic failed")
        for path in self._extra:
            fdm[path] = 0.0 if path == "gear/gear-cmd-norm" else 1.0
        fdm["propulsion/set-running"] = -1
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as err:
            raise TrimError(f"{self.model}: JSBSim trim failed ({err})") from err
        return TrimResult(
            throttle=fdm["fcs/throttle-cmd-norm[0]"],
            pitch_trim=fdm["fcs/pitch-trim-cmd-norm"],
            aileron=fdm["fcs/aileron-cmd-norm"],
            rudder=fdm["fcs/rudder-cmd-norm"],
            alpha_rad=fdm["aero/alpha-rad"],
            theta_rad=fdm["attitude/theta-rad"],
            gamma_rad=fdm["flight-path/gamma-rad"],
            airspeed_mps=ft_to_m(fdm["velocities/vt-fps"]),
        )

    def read(self) -> FdmSample:
        """The current state (the values of :data:`READ_PROPERTIES`)."""
        return _new_sample(FdmSample, [f() for f in self.getters])

    def write(self, elevator: float, aileron: float, rudder: float, throttle: float) -> None:
        """Write normalised control commands (throttle to every engine)."""
        self._elevator(elevator)
        self._aileron(aileron)
        self._rudder(rudder)
        for set_throttle in self._throttles:
            set_throttle(throttle)
