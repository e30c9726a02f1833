"""The autopilot as a JSBSim system: install it into a model copy, start it, command it.

``autopilot/jsbsim_autopilot.xml`` is the autopilot of :mod:`autopilot` (the
same laws, line for line) written as a JSBSim ``<system>``, so that JSBSim
executes it in C++ inside ``FGFDMExec.run()``. Python then touches each FDM
only to set three targets when a new command arrives and to read the state
when the simulation needs it, instead of reading 14 properties, running the
control laws and writing 4 commands at every autopilot tick. For 4 c172p that
halves the autopilot's cost: JSBSim's frames cost about 40 % more than bare
instead of about 80 % (README, benchmarks).

Where it sits: :class:`~atm_dnf.dynamics.jsbsim_models_dir.PrivateModels`
calls :func:`install_autopilot_system` on each cleaned aircraft copy;
:class:`~atm_dnf.dynamics.jsbsim_model.JSBSimModel` drives one
:class:`AutopilotSystem` per aircraft. The Python :class:`autopilot.Autopilot`
stays the reference implementation: ``tests/test_jsbsim_autopilot_system.py``
checks on real flights that both give the same surface commands, references
and saturation flags for the same airframe states.

The system does not implement position feedback (no shipped profile uses it):
with ``position_feedback = true`` JSBSimModel flies the Python autopilot.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jsbsim

from autopilot import AirframeState, AutopilotGains, AutopilotLimits, TrimPoint
from autopilot.lateral import BANK_INTEGRATION_BAND_RAD

#: Name of the system file (``<system file="..."/>``) inside a model copy.
SYSTEM_NAME = "atm_autopilot"
_THROTTLE_MARKER = "<!-- THROTTLE_OUTPUTS -->"


def system_template() -> str:
    """The text of ``autopilot/jsbsim_autopilot.xml`` (with its marker)."""
    return resources.files("autopilot").joinpath("jsbsim_autopilot.xml").read_text("utf-8")


def render_system(n_engines: int) -> str:
    """The system XML for an aircraft with ``n_engines`` (>= 1) engines."""
    if n_engines < 1:
        raise ValueError(f"n_engines must be >= 1, got {n_engines}")
    text = system_template()
    if _THROTTLE_MARKER not in text:
        raise RuntimeError("autopilot/jsbsim_autopilot.xml lost its THROTTLE_OUTPUTS marker")
    outputs = "".join(f"<output>fcs/throttle-cmd-norm[{i}]</output>" for i in range(n_engines))
    return text.replace(_THROTTLE_MARKER, outputs)


def count_engines(fdm_config: ET.Element) -> int:
    """Number of ``<propulsion><engine>`` elements of an aircraft's ``<fdm_config>``."""
    return len(fdm_config.findall("./propulsion/engine"))


def install_autopilot_system(fdm_config: ET.Element, model_dir: Path) -> None:
    """Write the system file into ``model_dir/Systems`` and reference it from the aircraft.

    Parameters
    ----------
    fdm_config : Element
        The aircraft's root element (modified in place: one ``<system>`` child added).
    model_dir : Path
        The aircraft's folder in the private copy.
    """
    n_engines = count_engines(fdm_config)
    if n_engines < 1:
        raise ValueError(f"aircraft in {model_dir} has no <propulsion><engine>")
    systems = model_dir / "Systems"
    systems.mkdir(parents=True, exist_ok=True)
    (systems / f"{SYSTEM_NAME}.xml").write_text(render_system(n_engines), "utf-8")
    ET.SubElement(fdm_config, "system", {"file": SYSTEM_NAME})


@dataclass(frozen=True)
class SystemSnapshot:
    """What the system computed in its last update (one aircraft).

    Attributes
    ----------
    elevator, aileron, rudder, throttle : float
        Normalised surface and throttle commands.
    speed_ref_mps, gamma_ref_rad, course_ref_rad, bank_cmd_rad : float
        References and bank command.
    envelope_saturated, control_saturated : bool
        As :class:`autopilot.autopilot.AutopilotDiagnostics`.
    cross_track_m, height_error_m : float
        Always 0 (the system has no position feedback); there for the same
        fields as the Python autopilot's diagnostics.
    """

    elevator: float
    aileron: float
    rudder: float
    throttle: float
    speed_ref_mps: float
    gamma_ref_rad: float
    course_ref_rad: float
    bank_cmd_rad: float
    envelope_saturated: bool
    control_saturated: bool
    cross_track_m: float = 0.0
    height_error_m: float = 0.0


def _parameters(
    gains: AutopilotGains,
    limits: AutopilotLimits,
    trim: TrimPoint,
    frames_per_update: int,
    frame_s: float,
) -> dict[str, float]:
    """Property -> value of every parameter, derived as lateral.py / longitudinal.py do."""
    pitch_span = limits.max_pitch_rad - limits.min_pitch_rad
    return {
        "atm-ap/frames-per-update": frames_per_update,
        "atm-ap/dt-s": frames_per_update * frame_s,
        "atm-ap/limit/min-speed-mps": limits.min_speed_mps,
        "atm-ap/limit/max-speed-mps": limits.max_speed_mps,
        "atm-ap/limit/max-accel-mps2": limits.max_accel_mps2,
        "atm-ap/limit/max-bank-rad": limits.max_bank_rad,
        "atm-ap/limit/max-roll-rate-radps": limits.max_roll_rate_radps,
        "atm-ap/limit/max-turn-rate-radps": limits.max_turn_rate_radps,
        "atm-ap/limit/max-climb-rad": limits.max_climb_rad,
        "atm-ap/limit/max-descent-rad": limits.max_descent_rad,
        "atm-ap/limit/max-elevation-rate-radps": limits.max_elevation_rate_radps,
        "atm-ap/limit/max-course-error-rad": limits.max_course_error_rad,
        "atm-ap/limit/max-gamma-error-rad": limits.max_gamma_error_rad,
        "atm-ap/limit/gamma-soft-limit-s": limits.gamma_soft_limit_s,
        "atm-ap/limit/speed-protection-fraction": limits.speed_protection_fraction,
        "atm-ap/gain/speed-kp": gains.speed_kp,
        "atm-ap/gain/speed-ki": gains.speed_ki,
        "atm-ap/gain/throttle-per-sin-gamma": gains.throttle_per_sin_gamma,
        "atm-ap/gain/throttle-per-load-factor": gains.throttle_per_load_factor,
        "atm-ap/gain/course-gain-ps": gains.course_gain_ps,
        "atm-ap/gain/bank-kp": gains.bank_kp,
        "atm-ap/gain/bank-ki": gains.bank_ki,
        "atm-ap/gain/bank-kd": gains.bank_kd,
        "atm-ap/gain/gamma-kp": gains.gamma_kp,
        "atm-ap/gain/gamma-ki": gains.gamma_ki,
        "atm-ap/gain/pitch-kp": gains.pitch_kp,
        "atm-ap/gain/pitch-ki": gains.pitch_ki,
        "atm-ap/gain/pitch-kd": gains.pitch_kd,
        "atm-ap/gain/pitch-per-load-factor-rad": gains.pitch_per_load_factor_rad,
        "atm-ap/gain/beta-k": gains.beta_k,
        "atm-ap/gain/yaw-damper-k": gains.yaw_damper_k,
        "atm-ap/trim/speed-mps": trim.speed_mps,
        "atm-ap/trim/gamma-rad": trim.gamma_rad,
        "atm-ap/trim/alpha-rad": trim.alpha_rad,
        "atm-ap/trim/throttle": trim.throttle,
        "atm-ap/trim/elevator": trim.elevator,
        "atm-ap/trim/aileron": trim.aileron,
        "atm-ap/trim/rudder": trim.rudder,
        # lateral.LateralController.bank_pid
        "atm-ap/pid/bank-out-min": -1.0 - trim.aileron,
        "atm-ap/pid/bank-out-max": 1.0 - trim.aileron,
        "atm-ap/pid/bank-integral-limit": 0.3,
        "atm-ap/pid/bank-integration-band-rad": BANK_INTEGRATION_BAND_RAD,
        # longitudinal.LongitudinalController.gamma_pid, pitch_pid, speed_pid
        "atm-ap/pid/gamma-out-min": limits.min_pitch_rad,
        "atm-ap/pid/gamma-out-max": limits.max_pitch_rad,
        "atm-ap/pid/gamma-integral-limit": 0.25 * pitch_span,
        "atm-ap/pid/pitch-out-min": -1.0 + trim.elevator,
        "atm-ap/pid/pitch-out-max": 1.0 + trim.elevator,
        "atm-ap/pid/pitch-integral-limit": 0.5,
        "atm-ap/pid/speed-out-min": -trim.throttle,
        "atm-ap/pid/speed-out-max": 1.0 - trim.throttle,
        "atm-ap/pid/speed-integral-limit": 1.0,
    }


#: The surface and throttle commands of the last update (read by :meth:`AutopilotSystem.snapshot`).
_OUTPUT_PROPERTIES = (
    "atm-ap/out/elevator-cmd-norm",
    "atm-ap/out/aileron-cmd-norm",
    "atm-ap/out/rudder-cmd-norm",
    "atm-ap/out/throttle-cmd-norm",
)
#: What :meth:`AutopilotSystem.tracking_row` reads, in its order.
TRACKING_PROPERTIES = (
    "atm-ap/ref/speed-mps",
    "atm-ap/ref/gamma-rad",
    "atm-ap/ref/course-rad",
    "atm-ap/bank-cmd-rad",
    "atm-ap/diag/envelope-saturated",
    "atm-ap/diag/control-saturated",
)
TARGET_PROPERTIES = (
    "atm-ap/target/speed-mps",
    "atm-ap/target/gamma-rate-radps",
    "atm-ap/target/course-rate-radps",
)


class AutopilotSystem:
    """The installed system of one FDM: parameters, start, targets, read-back.

    Parameters
    ----------
    fdm : jsbsim.FGFDMExec
        An aircraft loaded from a model copy with the system installed.

    Raises
    ------
    KeyError
        If the FDM lacks the system's properties (not installed).
    """

    def __init__(self, fdm: jsbsim.FGFDMExec) -> None:
        pm = fdm.get_property_manager()
        if not pm.hasNode("atm-ap/engaged"):
            raise KeyError("the aircraft was loaded without the atm_autopilot system")
        self._fdm = fdm
        self._pm = pm
        self._set_target = [self._node(p).set_double_value for p in TARGET_PROPERTIES]
        self._outputs = [self._node(p).get_double_value for p in _OUTPUT_PROPERTIES]
        self._tracking = [self._node(p).get_double_value for p in TRACKING_PROPERTIES]
        self._envelope_flag = self._node("atm-ap/diag/envelope-saturated").get_double_value
        self._non_finite_flag = self._node("atm-ap/diag/non-finite").get_double_value

    def _node(self, path: str) -> jsbsim.FGPropertyNode:
        node = self._pm.get_node(path)
        if node is None:
            raise KeyError(f"the atm_autopilot system lacks property {path}")
        return node

    def getters(self, paths: tuple[str, ...]) -> list[Callable[[], float]]:
        """Cached getters of the system's properties ``paths``, in their order."""
        return [self._node(p).get_double_value for p in paths]

    def setters(self, paths: tuple[str, ...]) -> list[Callable[[float], object]]:
        """Cached setters of the system's properties ``paths``, in their order."""
        return [self._node(p).set_double_value for p in paths]

    def _write(self, path: str, value: float) -> None:
        self._node(path).set_double_value(float(value))

    def engage(
        self,
        gains: AutopilotGains,
        limits: AutopilotLimits,
        trim: TrimPoint,
        frames_per_update: int,
        frame_s: float,
        airframe: AirframeState,
    ) -> None:
        """Write the parameters, start the states at ``airframe`` and engage.

        The states start as :meth:`autopilot.Autopilot.reset` starts them: the
        references at the measured (clipped) speed, flight path and course, the
        bank command at the measured (clipped) bank, every integrator empty. The
        first update runs in the next frame, then every ``frames_per_update``
        (= 120 / autopilot_hz) frames of ``frame_s`` (1/120) seconds.
        """
        if frames_per_update < 1:
            raise ValueError(f"frames_per_update must be >= 1, got {frames_per_update}")
        for path, value in _parameters(gains, limits, trim, frames_per_update, frame_s).items():
            self._write(path, value)
        speed = min(max(airframe.airspeed_mps, limits.min_speed_mps), limits.max_speed_mps)
        gamma = min(max(airframe.gamma_rad, -limits.max_descent_rad), limits.max_climb_rad)
        bank = min(max(airframe.bank_rad, -limits.max_bank_rad), limits.max_bank_rad)
        start = {
            "atm-ap/ref/speed-mps": speed,
            "atm-ap/ref/gamma-rad": gamma,
            "atm-ap/ref/course-rad": airframe.course_rad,
            "atm-ap/bank-cmd-rad": bank,
            "atm-ap/pid/bank-integral": 0.0,
            "atm-ap/pid/gamma-integral": 0.0,
            "atm-ap/pid/pitch-integral": 0.0,
            "atm-ap/pid/speed-integral": 0.0,
            "atm-ap/target/speed-mps": speed,
            "atm-ap/target/gamma-rate-radps": 0.0,
            "atm-ap/target/course-rate-radps": 0.0,
            "atm-ap/diag/envelope-saturated": 0.0,
            "atm-ap/diag/control-saturated": 0.0,
            "atm-ap/diag/non-finite": 0.0,
            "atm-ap/frame-phase": 0.0,
        }
        for path, value in start.items():
            self._write(path, value)
        self._write("atm-ap/engaged", 1.0)

    def set_targets(
        self, speed_mps: float, gamma_rate_radps: float, course_rate_radps: float
    ) -> None:
        """The speed [m/s], flight-path rate and course rate [rad/s] to track."""
        set_speed, set_gamma_rate, set_course_rate = self._set_target
        set_speed(speed_mps)
        set_gamma_rate(gamma_rate_radps)
        set_course_rate(course_rate_radps)

    def non_finite(self) -> bool:
        """True once an update met a NaN or infinite value (a clip would hide it)."""
        return self._non_finite_flag() != 0.0

    def envelope_saturated(self) -> bool:
        """The last update's envelope-saturation flag."""
        return self._envelope_flag() != 0.0

    def tracking_row(self) -> list[float]:
        """(speed ref [m/s], flight-path ref, course ref, bank command [rad], envelope
        flag, control flag [0/1]) of the last update: the per-log-tick read."""
        return [f() for f in self._tracking]

    def snapshot(self) -> SystemSnapshot:
        """Everything the last update computed."""
        elevator, aileron, rudder, throttle = (f() for f in self._outputs)
        speed, gamma, course, bank, envelope, control = self.tracking_row()
        return SystemSnapshot(
            elevator=elevator,
            aileron=aileron,
            rudder=rudder,
            throttle=throttle,
            speed_ref_mps=speed,
            gamma_ref_rad=gamma,
            course_ref_rad=course,
            bank_cmd_rad=bank,
            envelope_saturated=envelope != 0.0,
            control_saturated=control != 0.0,
        )
