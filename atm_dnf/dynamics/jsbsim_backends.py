"""Where a JSBSim fleet's autopilot runs: two strategies behind one interface.

:class:`~atm_dnf.dynamics.jsbsim_model.JSBSimModel` owns one
:class:`AutopilotBackend` for its N aircraft and calls it at four points:
``engage`` after the trims, ``set_targets`` once per held command, ``fly`` for
the JSBSim frames of every step, and ``envelope_saturated`` / ``aims`` for the
saturation flags and the logged diagnostics. ``fly`` also reads every aircraft's
state at the end of the step (its FdmSample fields and the backend's
``readback_properties``, through getters the model makes with
``readback_getters``), each aircraft right after its last frame, while its FDM is
still in the caches. The two strategies:

- :class:`SystemAutopilots` (``autopilot_backend = "jsbsim"``, the default):
  the laws as a JSBSim system (:mod:`atm_dnf.dynamics.jsbsim_autopilot`),
  executed by JSBSim inside ``run()``; ``fly`` only calls ``run()``, aircraft by
  aircraft; its non-finite and envelope flags come with the read-back.
- :class:`PythonAutopilots` (``autopilot_backend = "python"``): the laws of
  :mod:`autopilot`, compiled for the whole fleet
  (:mod:`atm_dnf.dynamics.autopilot_kernels`), run before every
  ``frames_per_update``-th frame counted from the engagement, reading the fleet's
  airframes and writing the surface commands itself. Its laws equal
  :class:`autopilot.Autopilot`'s, the reference the system is tested equal to; it
  is the only backend with position feedback.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from atm_dnf.dynamics.autopilot_kernels import (
    D_BANK_CMD,
    D_CONTROL_SATURATED,
    D_COURSE_REF,
    D_CROSS_TRACK,
    D_ENVELOPE_SATURATED,
    D_GAMMA_REF,
    D_HEIGHT_ERROR,
    D_SPEED_REF,
    N_AIRFRAME,
    N_COMMANDS,
    FleetAutopilot,
    airframe_row,
)
from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.dynamics.jsbsim_autopilot import (
    TARGET_PROPERTIES,
    TRACKING_PROPERTIES,
    AutopilotSystem,
)
from atm_dnf.dynamics.jsbsim_fdm import JSBSIM_HZ, FdmSample, JSBSimAircraft
from atm_dnf.dynamics.jsbsim_readback import airframe_columns, fleet_airframes, frame_parameters
from atm_dnf.geodesy import FastLocalFrame
from atm_dnf.state import BoolArray, FloatArray
from atm_dnf.units import ft_to_m
from autopilot import AirframeState, AutopilotGains, AutopilotLimits, TrimPoint
from autopilot.pid import wrap_pi

#: Checks a read of every aircraft's FdmSample fields, shape (N, len(FdmSample._fields))
#: in their order, for failures (the model's; raises FlightModelFailure).
CheckFleet = Callable[[FloatArray], None]
#: Per aircraft, the getters of its read-back row (FdmSample fields, then the backend's
#: ``readback_properties``).
Readback = Sequence[Sequence[Callable[[], float]]]


@dataclass(frozen=True)
class AutopilotSetup:
    """What one aircraft's autopilot is engaged with.

    Attributes
    ----------
    gains : AutopilotGains
    limits : AutopilotLimits
    trim : TrimPoint
        The trimmed start.
    """

    gains: AutopilotGains
    limits: AutopilotLimits
    trim: TrimPoint


class AutopilotAims(NamedTuple):
    """What every autopilot aimed at in its last update, arrays of shape (N,).

    Attributes
    ----------
    speed_ref_mps, elevation_ref_rad, azimuth_ref_rad : ndarray
        Integrated references of speed [m/s], flight path and course [rad]
        (named as :class:`~atm_dnf.dynamics.jsbsim_model.TrackingDiagnostics` names them).
    bank_cmd_rad : ndarray
        Coordinated-turn bank command [rad].
    cross_track_m, height_error_m : ndarray
        Position-loop errors [m] (0 without position feedback).
    envelope_saturated, control_saturated : ndarray of bool
        As :class:`autopilot.AutopilotDiagnostics`.
    """

    speed_ref_mps: FloatArray
    elevation_ref_rad: FloatArray
    azimuth_ref_rad: FloatArray
    bank_cmd_rad: FloatArray
    cross_track_m: FloatArray
    height_error_m: FloatArray
    envelope_saturated: BoolArray
    control_saturated: BoolArray


def airframe_of(sample: FdmSample, frame: FastLocalFrame) -> AirframeState:
    """The autopilot's view of one aircraft (SI, local NED, course wrapped to (-pi, pi])."""
    north, east, down = frame.geodetic_to_ned(sample.lat_deg, sample.lon_deg, sample.alt_m)
    return AirframeState(
        north_m=north,
        east_m=east,
        down_m=down,
        airspeed_mps=ft_to_m(sample.airspeed_fps),
        gamma_rad=sample.gamma_rad,
        course_rad=wrap_pi(sample.course_rad),
        bank_rad=sample.bank_rad,
        pitch_rad=sample.pitch_rad,
        p_radps=sample.p_radps,
        q_radps=sample.q_radps,
        r_radps=sample.r_radps,
        alpha_rad=sample.alpha_rad,
        beta_rad=sample.beta_rad,
    )


class AutopilotBackend(ABC):
    """The autopilots of N JSBSim aircraft, wherever they run.

    Parameters
    ----------
    frames_per_update : int
        JSBSim frames per autopilot update (120 / autopilot_hz).
    frame : FastLocalFrame
        The scenario's local frame (for the airframe states).
    check : callable
        Checks a read of every aircraft's FdmSample fields for failures (for a
        backend that reads the state between the frames of a step).
    """

    #: The ``autopilot_backend`` name.
    name: ClassVar[str]
    #: Whether the aircraft must be loaded with the autopilot system installed.
    installs_system: ClassVar[bool]
    #: Whether it implements the gains' ``position_feedback``.
    position_feedback: ClassVar[bool]
    #: Autopilot properties the model reads with every aircraft's state at the end of a
    #: step (after the FdmSample fields, in this order); the first, if any, is the
    #: non-finite flag.
    readback_properties: ClassVar[tuple[str, ...]] = ()

    def __init__(self, frames_per_update: int, frame: FastLocalFrame, check: CheckFleet) -> None:
        self.frames_per_update = frames_per_update
        self.frame = frame
        self.check_read = check

    @property
    @abstractmethod
    def engaged(self) -> bool:
        """True between :meth:`engage` and :meth:`close`."""

    @abstractmethod
    def engage(
        self,
        aircraft: Sequence[JSBSimAircraft],
        setups: Sequence[AutopilotSetup],
        airframes: Sequence[AirframeState],
    ) -> None:
        """Start one autopilot per trimmed aircraft at its measured airframe state."""

    @abstractmethod
    def set_targets(self, targets: FloatArray) -> None:
        """New targets, shape (N, 3): (speed [m/s], flight-path rate, course rate [rad/s]).

        The array is the model's and is not changed after the call (it may be kept).
        """

    @abstractmethod
    def fly(self, n_frames: int, values: FloatArray, readback: Readback) -> FloatArray:
        """Run ``n_frames`` JSBSim frames of every aircraft with the autopilots in them.

        Parameters
        ----------
        n_frames : int
            JSBSim frames (>= 1).
        values : ndarray, shape (N, K)
            The model's last read-back: every aircraft's current FdmSample fields
            (in their order, read and checked by the model), then its
            :data:`readback_properties`.
        readback : sequence of N sequences of K getters
            The getters of a read-back row, aircraft by aircraft.

        Returns
        -------
        ndarray, shape (N, K)
            The read-back after the frames (not checked: the model checks it), each
            aircraft read right after its last frame.
        """

    def check(self) -> None:
        """Raise :class:`FlightModelFailure` if an autopilot met a NaN (default: none can)."""

    def readback_getters(self) -> list[Callable[[], float]]:
        """Getters of :data:`readback_properties` for every aircraft, aircraft by aircraft."""
        return []

    @abstractmethod
    def envelope_saturated(self, readback: FloatArray) -> BoolArray | None:
        """Each autopilot's envelope flag, shape (N,), or None if no autopilot has
        updated since the last call (the flags cannot have changed).

        ``readback`` holds the values of :data:`readback_properties` read at the end
        of the step, shape (N, len(readback_properties)).
        """

    @abstractmethod
    def aims(self) -> AutopilotAims:
        """What every autopilot aimed at in its last update (the per-log-tick read)."""

    @abstractmethod
    def close(self) -> None:
        """Drop every reference to the aircraft."""


class SystemAutopilots(AutopilotBackend):
    """The autopilot as a JSBSim system in every FDM (``autopilot_backend = "jsbsim"``).

    JSBSim runs the update inside ``run()`` on the frames ``0, N, 2N, ...``
    after the engagement (N = ``frames_per_update``); Python sets three targets
    per held command and reads the flags. No position feedback.
    """

    name = "jsbsim"
    installs_system = True
    position_feedback = False
    readback_properties = ("atm-ap/diag/non-finite", "atm-ap/diag/envelope-saturated")

    def __init__(self, frames_per_update: int, frame: FastLocalFrame, check: CheckFleet) -> None:
        super().__init__(frames_per_update, frame, check)
        self.systems: list[AutopilotSystem] = []
        self._runs: list[Callable[[], bool]] = []
        self._set_targets: list[Callable[[float], object]] = []
        self._tracking: list[Callable[[], float]] = []

    @property
    def engaged(self) -> bool:
        return bool(self.systems)

    def engage(
        self,
        aircraft: Sequence[JSBSimAircraft],
        setups: Sequence[AutopilotSetup],
        airframes: Sequence[AirframeState],
    ) -> None:
        self.systems = []
        for ac, setup, airframe in zip(aircraft, setups, airframes, strict=True):
            system = AutopilotSystem(ac.fdm)
            system.engage(
                setup.gains,
                setup.limits,
                setup.trim,
                self.frames_per_update,
                1.0 / JSBSIM_HZ,
                airframe,
            )
            self.systems.append(system)
        self._runs = [ac.run for ac in aircraft]
        # Flat lists, aircraft by aircraft: one comprehension per read or write.
        self._set_targets = [f for s in self.systems for f in s.setters(TARGET_PROPERTIES)]
        self._tracking = [g for s in self.systems for g in s.getters(TRACKING_PROPERTIES)]

    def set_targets(self, targets: FloatArray) -> None:
        if targets.shape != (len(self.systems), 3):
            raise ValueError(
                f"set_targets: expected shape ({len(self.systems)}, 3), got {targets.shape}"
            )
        for set_value, value in zip(self._set_targets, targets.ravel().tolist(), strict=True):
            set_value(value)

    def fly(self, n_frames: int, values: FloatArray, readback: Readback) -> FloatArray:
        # Aircraft by aircraft: the aircraft do not interact within a step, so each FDM
        # flies its frames in a row while its data is in the caches (same states bit for
        # bit as frame by frame; for 16 c172p the frames cost a third less, README), and
        # is read right after them.
        row: list[float] = []
        for run, getters in zip(self._runs, readback, strict=True):
            for _ in range(n_frames):
                run()
            row += [get() for get in getters]
        return np.array(row).reshape(len(self._runs), -1)

    def check(self) -> None:
        for i, system in enumerate(self.systems):
            if system.non_finite():
                raise FlightModelFailure(
                    "non_finite", i, "the autopilot met a NaN or infinite value"
                )

    def readback_getters(self) -> list[Callable[[], float]]:
        return [g for s in self.systems for g in s.getters(self.readback_properties)]

    def envelope_saturated(self, readback: FloatArray) -> BoolArray:
        # Any frame of a step may hold an update: the flags are read every step.
        return readback[:, 1] != 0.0

    def aims(self) -> AutopilotAims:
        # One flat read, one array and one comparison: this runs at every log tick.
        rows = np.array([g() for g in self._tracking]).reshape(len(self.systems), -1)
        flags = rows[:, 4:6] != 0.0
        zeros = np.zeros(len(self.systems))
        return AutopilotAims(
            speed_ref_mps=rows[:, 0],
            elevation_ref_rad=rows[:, 1],
            azimuth_ref_rad=rows[:, 2],
            bank_cmd_rad=rows[:, 3],
            cross_track_m=zeros,  # no position feedback in the system
            height_error_m=zeros.copy(),
            envelope_saturated=flags[:, 0],
            control_saturated=flags[:, 1],
        )

    def close(self) -> None:
        self.systems = []
        self._runs = []
        self._set_targets = []
        self._tracking = []


class PythonAutopilots(AutopilotBackend):
    """The laws of :mod:`autopilot`, compiled for the fleet (``autopilot_backend = "python"``).

    Before every ``frames_per_update``-th frame counted from the engagement, one
    compiled call (:func:`~atm_dnf.dynamics.autopilot_kernels.fleet_update`) updates
    every aircraft's autopilot from the fleet's read-back (the values the model read
    at the end of the last step, or, between the frames of a step, the backend's own
    read, checked for failures by ``check``), and the elevator, aileron, rudder and
    throttle go out through one flat list of cached property setters. Between two
    updates each aircraft flies its frames in a row (the aircraft do not interact
    within a step: the same states bit for bit as frame by frame across the fleet),
    and when an update follows within the step, its 14 properties are read right
    after its frames, while its FDM is still in the caches (against one read after
    the whole fleet has flown, alternating runs: 4 c172p 0.313 -> 0.307 s, 16 c172p
    1.31 -> 1.19 s of the 60 s benchmark run). The controller state lives in (N, k)
    tables (:class:`~atm_dnf.dynamics.autopilot_kernels.FleetAutopilot`); the laws
    equal :class:`autopilot.Autopilot`'s (``tests/test_autopilot_kernels.py``).
    """

    name = "python"
    installs_system = False
    position_feedback = True

    def __init__(self, frames_per_update: int, frame: FastLocalFrame, check: CheckFleet) -> None:
        super().__init__(frames_per_update, frame, check)
        self.fleet: FleetAutopilot | None = None
        self._runs: list[Callable[[], bool]] = []
        self._setters: list[Callable[[float], object]] = []
        self._write_index = np.zeros(0, dtype=np.int64)  # commands.ravel() -> setters
        self._write_in_order = False  # the index is 0, 1, 2, ...
        self._targets = np.zeros((0, 3))
        self._airframes = np.zeros((0, N_AIRFRAME))
        self._columns = airframe_columns()
        self._frame_parameters = frame_parameters(frame)
        self._dt_s = frames_per_update / JSBSIM_HZ
        self._tick = 0  # JSBSim frames since the engagement
        self._updated = False  # an autopilot updated since envelope_saturated()

    @property
    def engaged(self) -> bool:
        return self.fleet is not None

    def engage(
        self,
        aircraft: Sequence[JSBSimAircraft],
        setups: Sequence[AutopilotSetup],
        airframes: Sequence[AirframeState],
    ) -> None:
        n = len(setups)
        fleet = FleetAutopilot.of([(s.gains, s.limits, s.trim) for s in setups])
        fleet.reset(np.array([airframe_row(a) for a in airframes], dtype=float).reshape(n, -1))
        self.fleet = fleet
        self._runs = [ac.run for ac in aircraft]
        self._setters = [s for ac in aircraft for s in ac.command_setters]
        self._write_index = np.array(
            [i * N_COMMANDS + c for i, ac in enumerate(aircraft) for c in ac.command_columns],
            dtype=np.int64,
        )
        # single-engine fleets write the commands table as it is, in its order
        self._write_in_order = np.array_equal(self._write_index, np.arange(n * N_COMMANDS))
        self._targets = np.zeros((n, 3))
        self._airframes = np.zeros((n, N_AIRFRAME))
        self._tick = 0
        self._updated = True

    def set_targets(self, targets: FloatArray) -> None:
        if self.fleet is None or targets.shape != self._targets.shape:
            raise ValueError(
                f"set_targets: expected shape {self._targets.shape}, got {targets.shape}"
            )
        self._targets = targets

    def fly(self, n_frames: int, values: FloatArray, readback: Readback) -> FloatArray:
        fleet = self.fleet
        if fleet is None:
            raise RuntimeError("PythonAutopilots.fly before engage")
        per_update = self.frames_per_update
        n = len(self._runs)
        done = 0
        while done < n_frames:
            phase = self._tick % per_update
            if phase == 0:
                if done > 0:
                    self.check_read(values)  # read between the frames of this step
                fleet_airframes(values, self._columns, self._frame_parameters, self._airframes)
                commands = fleet.update(self._targets, self._airframes, self._dt_s)
                flat = (
                    commands.ravel()
                    if self._write_in_order
                    else commands.ravel()[self._write_index]
                ).tolist()
                for set_value, value in zip(self._setters, flat, strict=True):
                    set_value(value)
                self._updated = True
            # Each aircraft's frames up to the next update or the end of the step, then
            # its read (for the update or for the model).
            frames = min(per_update - phase, n_frames - done)
            row: list[float] = []
            for run, getters in zip(self._runs, readback, strict=True):
                for _ in range(frames):
                    run()
                row += [get() for get in getters]
            values = np.array(row).reshape(n, -1)
            self._tick += frames
            done += frames
        return values

    def envelope_saturated(self, readback: FloatArray) -> BoolArray | None:
        if not self._updated or self.fleet is None:
            return None
        self._updated = False
        return self.fleet.diagnostics[:, D_ENVELOPE_SATURATED] != 0.0

    def aims(self) -> AutopilotAims:
        if self.fleet is None:
            raise RuntimeError("PythonAutopilots.aims before engage")
        # One transposed copy (this runs at every log tick): its rows are the columns,
        # and no later update can change them.
        d = self.fleet.diagnostics.T.copy()
        flags = d[D_ENVELOPE_SATURATED : D_CONTROL_SATURATED + 1] != 0.0
        return AutopilotAims(
            speed_ref_mps=d[D_SPEED_REF],
            elevation_ref_rad=d[D_GAMMA_REF],
            azimuth_ref_rad=d[D_COURSE_REF],
            bank_cmd_rad=d[D_BANK_CMD],
            cross_track_m=d[D_CROSS_TRACK],
            height_error_m=d[D_HEIGHT_ERROR],
            envelope_saturated=flags[0],
            control_saturated=flags[1],
        )

    def close(self) -> None:
        self.fleet = None
        self._runs = []
        self._setters = []


#: ``autopilot_backend`` name -> strategy.
BACKENDS: dict[str, type[AutopilotBackend]] = {
    b.name: b for b in (SystemAutopilots, PythonAutopilots)
}
