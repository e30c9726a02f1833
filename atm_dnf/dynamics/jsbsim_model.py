"""N JSBSim 6-DOF aircraft, each flown by an autopilot, behind the FlightModel interface.

Pipeline position: ``Commands (u, omega) -> autopilot (at autopilot_hz) -> fcs/* ->
FGFDMExec x N (at 120 Hz) -> FleetState``.

Two implementations of the same autopilot (:mod:`autopilot`) can fly, as the
two strategies of :mod:`atm_dnf.dynamics.jsbsim_backends`:

- ``autopilot_backend = "jsbsim"`` (the default): the laws as a JSBSim system
  (``autopilot/jsbsim_autopilot.xml``, :mod:`atm_dnf.dynamics.jsbsim_autopilot`),
  executed by JSBSim inside ``run()`` of the frames ``k % (120 / autopilot_hz)
  == 0`` (k counted from the reset). Python sets three targets per aircraft
  when a new command arrives and reads the state at the end of each step.
- ``autopilot_backend = "python"``: the laws of :class:`autopilot.Autopilot`,
  compiled for the whole fleet (:mod:`atm_dnf.dynamics.autopilot_kernels`), run
  before the JSBSim frames ``k % (120 / autopilot_hz) == 0``, reading the
  airframe states and writing the surface commands itself. Its laws are the
  reference the system is tested equal to; the only backend with position feedback.

The model implements :class:`~atm_dnf.dynamics.base.FlightModel`'s hooks:
``_hold`` clips each new command to the envelope's static limits as one (N, 3)
table (one compiled call) and hands the targets to the backend, ``_check_step``
accepts whole JSBSim periods, ``_advance`` has the backend fly the frames and read
every aircraft once after its last frame (its
:class:`~atm_dnf.dynamics.jsbsim_fdm.FdmSample` properties and its autopilot's
read-back flags, a list of getters per aircraft) and turns the values into the
FleetState and the failure test in one compiled pass
(:mod:`atm_dnf.dynamics.jsbsim_readback`); an aircraft it flags is checked again
by :mod:`atm_dnf.dynamics.jsbsim_failures`, which names the failure.

The commands are *targets*: ``u`` for the true airspeed, ``omega[:, 1]`` for
the flight-path-angle rate and ``omega[:, 2]`` for the course rate. The
autopilot integrates the (clipped) rates into reference angles and tracks them
(see :mod:`autopilot`); the paper's bank rate ``omega[:, 0]`` is ignored
because a fixed-wing aircraft's bank is slaved to its turn rate.

The FleetState read back from the FDMs:

- ``position_m``: local NED from :mod:`atm_dnf.geodesy` (exact tangent plane for
  north/east, ``z = -(h - h0)``);
- ``orientation_rad``: (bank = Euler phi, elevation = flight-path angle gamma,
  azimuth = course over ground psi_gt), i.e. the angles of the velocity vector
  as in the paper's kinematic model, not the body attitude;
- ``speed_mps``: true airspeed (no wind is simulated, so it equals the ground
  speed up to the earth-rotation terms, below 0.1 %);
- ``body_rates_radps``: JSBSim's body rates (``velocities/p-rad_sec``,
  ``q-rad_sec``, ``r-rad_sec``), what MAVLink's ATTITUDE sends as its rates.

``step(commands, dt)`` needs ``dt`` to be a whole number of JSBSim periods
(1/120 s); the autopilot runs on every ``120 / autopilot_hz``-th JSBSim step,
counted from the reset, so the result does not depend on how the caller splits
time into steps. Each aircraft is checked at the end of every step (and, with
the Python autopilot, at every autopilot tick); a failure raises
:class:`FlightModelFailure` with ``kind`` ``stall`` (angle of attack beyond
the stall angle, or airspeed below 0.9 of the minimum), ``loss_of_control``
(bank beyond 80 deg, pitch outside the failure range), ``ground_contact``
(height above ground below the profile's margin), ``non_finite``, or
``trim_failure`` (at reset).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from atm_dnf.dynamics.base import FlightModel, FlightModelFailure
from atm_dnf.dynamics.jsbsim_backends import (
    BACKENDS,
    AutopilotAims,
    AutopilotBackend,
    AutopilotSetup,
    airframe_of,
)
from atm_dnf.dynamics.jsbsim_failures import FailureThresholds, check_samples
from atm_dnf.dynamics.jsbsim_fdm import (
    JSBSIM_HZ,
    FdmSample,
    JSBSimAircraft,
    ModelSetupError,
    TrimError,
    TrimRequest,
    quiet_jsbsim,
    sample_of,
)
from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels
from atm_dnf.dynamics.jsbsim_readback import (
    clip_targets,
    fleet_readback,
    frame_parameters,
    readback_columns,
)
from atm_dnf.geodesy import FastLocalFrame, LocalFrame
from atm_dnf.profiles import AircraftProfile
from atm_dnf.scenario.aircraft import profiles_for_agents
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import (
    AZIMUTH,
    ELEVATION,
    Commands,
    Envelope,
    FleetState,
    FloatArray,
)
from autopilot import AutopilotGains, TrimPoint

#: Values of ``autopilot_backend``.
AUTOPILOT_BACKENDS = tuple(BACKENDS)

#: Number of FdmSample fields: the first columns of a read-back row.
_N_FIELDS = len(FdmSample._fields)
_P_COLUMN = FdmSample._fields.index("p_radps")
_BODY_RATE_COLUMNS = slice(_P_COLUMN, _P_COLUMN + 3)
"""Columns of p, q, r in the read-back table (FdmSample's field order: consecutive)."""
if FdmSample._fields[_BODY_RATE_COLUMNS] != ("p_radps", "q_radps", "r_radps"):
    raise RuntimeError("FdmSample must hold p_radps, q_radps, r_radps in a row")


@dataclass(frozen=True)
class TrackingDiagnostics:
    """What each autopilot aimed at after the last step (for tracking analyses).

    All arrays have shape (N,); angles [rad], speeds [m/s], distances [m].

    Attributes
    ----------
    speed_cmd_mps, elevation_rate_cmd_radps, azimuth_rate_cmd_radps : ndarray
        The commands flown (after the model's clip to the envelope's static limits).
    speed_ref_mps, elevation_ref_rad, azimuth_ref_rad : ndarray
        The autopilot's integrated references.
    bank_cmd_rad : ndarray
        Coordinated-turn bank command.
    cross_track_m, height_error_m : ndarray
        Position-loop errors (0 without position feedback).
    envelope_saturated : ndarray of bool
        An envelope limit shaped the autopilot's targets (speed range,
        acceleration, flight-path rate or range, turn rate, bank limit, leash).
    control_saturated : ndarray of bool
        A control limit was active (roll-rate limiter, pitch range, an actuator stop).
    """

    speed_cmd_mps: FloatArray
    elevation_rate_cmd_radps: FloatArray
    azimuth_rate_cmd_radps: FloatArray
    speed_ref_mps: FloatArray
    elevation_ref_rad: FloatArray
    azimuth_ref_rad: FloatArray
    bank_cmd_rad: FloatArray
    cross_track_m: FloatArray
    height_error_m: FloatArray
    envelope_saturated: np.ndarray
    control_saturated: np.ndarray

    def as_columns(self) -> dict[str, np.ndarray]:
        """The fields as unit-named ``states.csv`` columns (see :data:`DIAGNOSTIC_COLUMNS`)."""
        return {column: getattr(self, name) for name, column in DIAGNOSTIC_COLUMNS.items()}


#: TrackingDiagnostics field -> ``states.csv`` column.
DIAGNOSTIC_COLUMNS = {
    "speed_cmd_mps": "flown_u_mps",
    "elevation_rate_cmd_radps": "flown_omega_elevation_radps",
    "azimuth_rate_cmd_radps": "flown_omega_azimuth_radps",
    "speed_ref_mps": "ref_speed_mps",
    "elevation_ref_rad": "ref_elevation_rad",
    "azimuth_ref_rad": "ref_azimuth_rad",
    "bank_cmd_rad": "bank_cmd_rad",
    "cross_track_m": "cross_track_m",
    "height_error_m": "height_error_m",
    "envelope_saturated": "envelope_saturated",
    "control_saturated": "control_saturated",
}


#: The ``states.csv`` columns of :class:`AutopilotAims`' fields, in their order.
_AIM_COLUMNS = tuple(DIAGNOSTIC_COLUMNS[name] for name in AutopilotAims._fields)


def _resolve_backend(requested: str | None, position_feedback: bool) -> str:
    """The autopilot backend to fly (see :class:`JSBSimModel`)."""
    if requested is None:
        return "python" if position_feedback else "jsbsim"
    if requested not in AUTOPILOT_BACKENDS:
        raise ValueError(
            f"autopilot_backend: expected one of {AUTOPILOT_BACKENDS}, got {requested!r}"
        )
    if position_feedback and not BACKENDS[requested].position_feedback:
        raise ValueError(
            'autopilot_backend: position feedback is implemented by the "python" autopilot only'
        )
    return requested


class JSBSimModel(FlightModel):
    """A fleet of JSBSim aircraft flown by autopilots.

    Parameters
    ----------
    profiles : sequence of AircraftProfile
        One per aircraft.
    frame : LocalFrame
        Geodetic origin of the scenario's NED frame.
    envelope : Envelope or None
        Clip commands to it in :meth:`step` (the flyable policy).
    autopilot_hz : int
        Autopilot rate [Hz]; must divide 120.
    default_speed_mps : sequence of float or None
        Initial airspeed per aircraft used when the initial state's speed is not
        positive (default: each profile's cruise speed).
    position_feedback : bool or None
        Override the profiles' ``position_feedback`` setting.
    autopilot_backend : {"jsbsim", "python"} or None
        Where the autopilot runs (see the module docstring). None: ``"jsbsim"``
        unless an aircraft uses position feedback, which only the Python
        autopilot implements.
    """

    def __init__(
        self,
        profiles: Sequence[AircraftProfile],
        frame: LocalFrame,
        envelope: Envelope | None = None,
        autopilot_hz: int = 30,
        *,
        default_speed_mps: Sequence[float] | None = None,
        position_feedback: bool | None = None,
        autopilot_backend: str | None = None,
    ) -> None:
        super().__init__(len(profiles), envelope)
        if autopilot_hz <= 0 or JSBSIM_HZ % autopilot_hz != 0:
            raise ValueError(f"autopilot_hz: expected a divisor of {JSBSIM_HZ}, got {autopilot_hz}")
        self.profiles = list(profiles)
        self.frame = frame
        self._fast_frame = FastLocalFrame(frame)
        self.autopilot_hz = autopilot_hz
        self.default_speed_mps = (
            [p.envelope.cruise_speed_mps for p in self.profiles]
            if default_speed_mps is None
            else [float(v) for v in default_speed_mps]
        )
        self.position_feedback = position_feedback
        self._gains: list[AutopilotGains] = [
            p.gains
            if position_feedback is None
            else replace(p.gains, position_feedback=position_feedback)
            for p in self.profiles
        ]
        self.autopilot_backend = _resolve_backend(
            autopilot_backend, any(g.position_feedback for g in self._gains)
        )
        #: Where the autopilots run (the strategy named by ``autopilot_backend``).
        self.backend: AutopilotBackend = BACKENDS[self.autopilot_backend](
            JSBSIM_HZ // autopilot_hz, self._fast_frame, self._check_fleet
        )
        self.aircraft: list[JSBSimAircraft] = []
        self.trim_log: list[str] = []
        # The end-of-step read-back: every aircraft's FdmSample properties, then its
        # autopilot's read-back flags, one list of getters per aircraft (made at the reset).
        self._readback: list[list[Callable[[], float]]] = []
        self._width = _N_FIELDS + len(self.backend.readback_properties)
        self._columns = readback_columns(_N_FIELDS if self.backend.readback_properties else -1)
        # The check of the Python autopilot's read between frames (FdmSample fields only).
        self._sample_columns = readback_columns(-1)
        self._scratch_table = np.empty((self.n_agents, 7))
        self._frame_parameters = frame_parameters(self._fast_frame)
        self._values = np.zeros((self.n_agents, self._width))  # the last read-back
        self._thresholds = [
            FailureThresholds.from_si(
                min_agl_m=p.failure.min_agl_m,
                stall_alpha_rad=p.failure.stall_alpha_rad,
                min_speed_fraction=p.failure.min_speed_fraction,
                min_speed_mps=p.envelope.min_speed_mps,
                max_bank_rad=p.failure.max_bank_rad,
                min_pitch_rad=p.failure.min_pitch_rad,
                max_pitch_rad=p.failure.max_pitch_rad,
            )
            for p in self.profiles
        ]
        # (N, 6) thresholds in the read-back kernel's order (JSBSim's units)
        self._limits = np.array(
            [
                (
                    t.min_agl_ft,
                    t.stall_alpha_rad,
                    t.min_airspeed_fps,
                    t.max_bank_rad,
                    t.min_pitch_rad,
                    t.max_pitch_rad,
                )
                for t in self._thresholds
            ],
            dtype=float,
        ).reshape(self.n_agents, 6)
        # (low, high) bounds of (speed, flight-path rate, course rate), shape (N, 3) each
        self._target_bounds: tuple[FloatArray, FloatArray] | None = None
        if envelope is not None:
            lim_el, lim_az = envelope.max_elevation_rate_radps, envelope.max_turn_rate_radps
            self._target_bounds = (
                np.column_stack([envelope.min_speed_mps, -lim_el, -lim_az]),
                np.column_stack([envelope.max_speed_mps, lim_el, lim_az]),
            )
        self._n_frames = 0  # JSBSim frames per step of the accepted length
        # The held command as flown: (speed, flight-path rate, course rate), shape (N, 3)
        self._held_flown = np.zeros((self.n_agents, 3))
        self._held_saturated = np.zeros(self.n_agents, dtype=bool)  # ... shaped by a limit
        self._env_saturated = np.zeros(self.n_agents, dtype=bool)  # the autopilots' flags
        self._saturation_stale = True  # last_saturated needs recomputing
        self._logged_flown: FloatArray | None = None  # what diagnostics() reports as flown

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, envelope: Envelope | None, autopilot_backend: str | None = None
    ) -> JSBSimModel:
        """Build the model a scenario asks for (profiles from each agent's ``aircraft``).

        ``autopilot_backend`` is passed on to the constructor; None: the scenario's
        ``simulation.autopilot_backend``.

        Raises
        ------
        InputError
            If an agent has no valid profile. The rates are the loader's to check
            (``atm_dnf.scenario.consistency``); the constructor still refuses an
            ``autopilot_hz`` that does not divide JSBSim's 120 Hz.
        """
        sim = scenario.simulation  # rates were checked by the scenario loader (consistency.py)
        profiles = profiles_for_agents(scenario)
        world = scenario.world
        frame = LocalFrame(world.origin_lat_deg, world.origin_lon_deg, world.origin_alt_m)
        speeds = [
            a.speed_mps if a.speed_mps is not None else p.envelope.cruise_speed_mps
            for a, p in zip(scenario.agents, profiles, strict=True)
        ]
        return cls(
            profiles,
            frame,
            envelope,
            sim.autopilot_hz,
            default_speed_mps=speeds,
            autopilot_backend=(
                sim.autopilot_backend if autopilot_backend is None else autopilot_backend
            ),
        )

    # --- reset --------------------------------------------------------------------------

    def _reset(self, initial: FleetState) -> FleetState:
        self.close()
        log = quiet_jsbsim()
        self.aircraft = []
        backend = self.backend
        # The private model copy is only read while loading: delete it right away.
        with PrivateModels(with_autopilot=backend.installs_system) as models:
            for i, profile in enumerate(self.profiles):
                try:
                    self.aircraft.append(
                        JSBSimAircraft(
                            models,
                            profile.jsbsim_model,
                            piston=profile.piston,
                            retract_gear=profile.retract_gear,
                        )
                    )
                except ModelSetupError as err:
                    raise FlightModelFailure("trim_failure", i, str(err)) from err
        lat, lon, alt = self.frame.ned_to_geodetic(initial.position_m)
        setups: list[AutopilotSetup] = []
        for i, (ac, profile) in enumerate(zip(self.aircraft, self.profiles, strict=True)):
            speed = float(initial.speed_mps[i])
            if not speed > 0.0:
                speed = self.default_speed_mps[i]
            request = TrimRequest(
                lat_deg=float(lat[i]),
                lon_deg=float(lon[i]),
                alt_m=float(alt[i]),
                airspeed_mps=speed,
                course_rad=float(initial.orientation_rad[i, AZIMUTH]),
                gamma_rad=float(initial.orientation_rad[i, ELEVATION]),
            )
            try:
                trim = ac.trim(request)
            except TrimError as err:
                why = "; ".join(dict.fromkeys(log.records[-3:]))
                raise FlightModelFailure(
                    "trim_failure",
                    i,
                    f"{profile.name} at {request.alt_m:.0f} m, {speed:.1f} m/s, "
                    f"flight path {math.degrees(request.gamma_rad):.1f} deg: {err}"
                    + (f" ({why})" if why else ""),
                ) from err
            self.trim_log.extend(log.records)
            log.records.clear()
            trim_point = TrimPoint(
                speed_mps=trim.airspeed_mps,
                gamma_rad=trim.gamma_rad,
                alpha_rad=trim.alpha_rad,
                throttle=trim.throttle,
                elevator=0.0,
                aileron=trim.aileron,
                rudder=trim.rudder,
            )
            setups.append(AutopilotSetup(self._gains[i], profile.autopilot_limits(), trim_point))
        samples = [ac.read() for ac in self.aircraft]
        backend.engage(self.aircraft, setups, [airframe_of(s, self._fast_frame) for s in samples])
        flags = backend.readback_getters()
        n_flags = len(backend.readback_properties)
        self._readback = [
            [*ac.getters, *flags[i * n_flags : (i + 1) * n_flags]]
            for i, ac in enumerate(self.aircraft)
        ]
        table = self._read_state(
            np.array([g() for getters in self._readback for g in getters]).reshape(
                self.n_agents, self._width
            )
        )
        state = FleetState(
            table[:, 0:3], table[:, 3:6], table[:, 6], initial.active.copy(), self._body_rates()
        )
        self._env_saturated = np.zeros(self.n_agents, dtype=bool)
        self._saturation_stale = True
        self._logged_flown = np.column_stack([state.speed_mps, np.zeros((self.n_agents, 2))])
        return state

    # --- stepping (the hooks of FlightModel.step) -----------------------------------------

    def _check_step(self, dt_s: float) -> None:
        """A step is a whole number of JSBSim periods (1/120 s)."""
        n_frames = round(dt_s * JSBSIM_HZ)
        if n_frames < 1 or abs(n_frames - dt_s * JSBSIM_HZ) > 1e-6:
            raise ValueError(
                f"dt_s: expected a whole number of JSBSim periods (1/{JSBSIM_HZ} s), got {dt_s}"
            )
        self._n_frames = n_frames

    def _hold(self, commands: Commands) -> None:
        """Clip a new command to the envelope's static limits and hand it to the autopilots.

        Speed range, flight-path-rate and turn-rate limits are applied here, once
        per held command; the time-dependent limits (acceleration, flight-path
        range) are applied by the autopilot's reference at the autopilot rate:
        clipping the speed against the lagging airspeed at every 1/120 s step, as
        the kinematic model does, would hold the command a hair above the
        airspeed and never let the aircraft accelerate at its limit. The bank
        rate is not flown (bank follows the turn rate).
        """
        n = self.n_agents
        # One (N, 3) table of the flown targets (speed, flight-path rate, course rate),
        # clipped against (N, 3) bounds made once, in one compiled call.
        if self._target_bounds is not None:
            low, high = self._target_bounds
            flown = np.empty((n, 3))
            saturated = np.empty(n, dtype=bool)
            clip_targets(commands.u_mps, commands.omega_radps, low, high, flown, saturated)
            self._held_saturated = saturated
        else:
            flown = np.empty((n, 3))
            flown[:, 0] = commands.u_mps
            flown[:, 1:] = commands.omega_radps[:, ELEVATION:]
            self._held_saturated = np.zeros(n, dtype=bool)
        self._saturation_stale = True
        self._held_flown = flown
        self.backend.set_targets(flown)

    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        """Fly the held command for the accepted step; ``last_saturated`` is True where
        an envelope limit shaped the command flown during it."""
        backend = self.backend
        table = self._read_state(backend.fly(self._n_frames, self._values, self._readback))
        self._logged_flown = self._held_flown
        # The latest autopilot update governs every JSBSim step until the next one.
        env_saturated = backend.envelope_saturated(self._values[:, _N_FIELDS:])
        if env_saturated is not None:
            self._env_saturated = env_saturated
            self._saturation_stale = True
        if self._saturation_stale:
            self.last_saturated = self._held_saturated | self._env_saturated
            self._saturation_stale = False
        return FleetState(
            table[:, 0:3], table[:, 3:6], table[:, 6], self.state.active.copy(), self._body_rates()
        )

    def _read_state(self, values: FloatArray) -> FloatArray:
        """Keep and check a read of every aircraft; the FleetState table, shape (N, 7).

        ``values`` (N, K), the FdmSample fields and the backend's read-back flags of
        every aircraft (read by the backend's ``fly`` after the frames, or at the
        reset), becomes ``self._values``; one compiled pass
        (:func:`~atm_dnf.dynamics.jsbsim_readback.fleet_readback`) gives the NED
        position, the velocity angles, the airspeed [m/s] and the failure test; an
        aircraft it flags goes through the exact checks, which raise
        :class:`FlightModelFailure` naming the failure.
        """
        n = self.n_agents
        self._values = values
        table = np.empty((n, 7))
        suspect = fleet_readback(
            values, _N_FIELDS, self._columns, self._limits, self._frame_parameters, table
        )
        if suspect >= 0:
            self.backend.check()
            check_samples(self.last_samples(), self._thresholds)
        return table

    def _body_rates(self) -> FloatArray:
        """Body rates (p, q, r) [rad/s] of the last read-back, shape (N, 3) (JSBSim's
        ``velocities/p-rad_sec`` ...: what ATTITUDE's rate fields carry)."""
        # A basic slice and one copy (fancy indexing cost 1.5 us warm, 8 us in a run).
        return self._values[:, _BODY_RATE_COLUMNS].copy()

    def last_samples(self) -> list[FdmSample]:
        """Every aircraft's FdmSample of the last read-back (the end of the last step or
        the reset), built on demand: the per-step path keeps the values as one array."""
        return [sample_of(row) for row in self._values[:, :_N_FIELDS].tolist()]

    def _check_fleet(self, values: FloatArray) -> None:
        """Check a read of every aircraft's FdmSample fields, shape (N, len(FdmSample._fields)),
        for failures (raises FlightModelFailure); the Python autopilot's read between the
        frames of a step.

        The compiled test of :func:`~atm_dnf.dynamics.jsbsim_readback.fleet_readback` (its
        table is not used); a flagged aircraft goes through the exact checks, as in
        :meth:`_read_state`.
        """
        suspect = fleet_readback(
            values,
            _N_FIELDS,
            self._sample_columns,
            self._limits,
            self._frame_parameters,
            self._scratch_table,
        )
        if suspect >= 0:
            self.backend.check()
            check_samples([sample_of(row) for row in values.tolist()], self._thresholds)

    # --- diagnostics --------------------------------------------------------------------

    @property
    def last_tracking(self) -> TrackingDiagnostics | None:
        """What each autopilot aimed at after the last step (None before the reset)."""
        flown = self._logged_flown
        if not self.backend.engaged or flown is None:
            return None
        return TrackingDiagnostics(
            speed_cmd_mps=flown[:, 0].copy(),
            elevation_rate_cmd_radps=flown[:, 1].copy(),
            azimuth_rate_cmd_radps=flown[:, 2].copy(),
            **self.backend.aims()._asdict(),
        )

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-aircraft tracking diagnostics of the last step, unit-named columns of shape (N,).

        The columns of :attr:`last_tracking`, built without it (this runs at every log tick).
        """
        flown = self._logged_flown
        if not self.backend.engaged or flown is None:
            raise RuntimeError("JSBSimModel.reset() must be called before use")
        rows = flown.T.copy()  # one copy; its rows are the columns
        columns: dict[str, np.ndarray] = {
            "flown_u_mps": rows[0],
            "flown_omega_elevation_radps": rows[1],
            "flown_omega_azimuth_radps": rows[2],
        }
        columns.update(zip(_AIM_COLUMNS, self.backend.aims(), strict=True))
        return columns

    def close(self) -> None:
        """Drop the FDM instances."""
        self.aircraft = []
        self.backend.close()
