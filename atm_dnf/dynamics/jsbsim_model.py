"""N JSBSim 6-DOF aircraft, each flown by an autopilot, behind the FlightModel interface.

Pipeline position: ``Commands (u, omega) -> autopilot (at autopilot_hz) -> fcs/* ->
FGFDMExec x N (at 120 Hz) -> FleetState``.

Two implementations of the same autopilot (:mod:`autopilot`) can fly:

- ``autopilot_backend = "jsbsim"`` (the default): the laws as a JSBSim system
  (``autopilot/jsbsim_autopilot.xml``, :mod:`atm_dnf.dynamics.jsbsim_autopilot`),
  executed by JSBSim inside ``run()`` of the frames ``k % (120 / autopilot_hz)
  == 0`` (k counted from the reset). Python sets three targets per aircraft
  when a new command arrives and reads the state at the end of each step. For
  4 c172p the frames then cost about 40 % more than bare JSBSim's (measured in
  ``benchmarks/bench_jsbsim.py``'s setting; the Python autopilot: about 80 %).
- ``autopilot_backend = "python"``: :class:`autopilot.Autopilot` runs in Python
  before the JSBSim frames ``k % (120 / autopilot_hz) == 0``, reading the
  airframe state and writing the surface commands itself. It is the reference
  the system is tested equal to, and the only one with position feedback.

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
  speed up to the earth-rotation terms, below 0.1 %).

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
from atm_dnf.dynamics.jsbsim_autopilot import AutopilotSystem
from atm_dnf.dynamics.jsbsim_fdm import (
    JSBSIM_HZ,
    JSBSimAircraft,
    ModelSetupError,
    TrimError,
    TrimRequest,
    quiet_jsbsim,
)
from atm_dnf.dynamics.jsbsim_models_dir import PrivateModels
from atm_dnf.errors import InputError, problem
from atm_dnf.geodesy import FT_M, FastLocalFrame, LocalFrame
from atm_dnf.profiles import AircraftProfile
from atm_dnf.scenario.aircraft import profiles_for_agents
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import (
    AZIMUTH,
    BANK,
    ELEVATION,
    Commands,
    Envelope,
    FleetState,
    FloatArray,
    check_shape,
)
from autopilot import AirframeState, Autopilot, AutopilotGains, Targets, TrimPoint
from autopilot.pid import wrap_pi

#: Values of ``autopilot_backend``.
AUTOPILOT_BACKENDS = ("jsbsim", "python")


@dataclass(frozen=True)
class TrackingDiagnostics:
    """What each autopilot aimed at after the last step (for tracking analyses).

    All arrays have shape (N,); angles [rad], speeds [m/s], distances [m].

    Attributes
    ----------
    speed_cmd_mps, elevation_rate_cmd_radps, azimuth_rate_cmd_radps : ndarray
        The commands the model received (after the base class's envelope clip).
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


def _resolve_backend(requested: str | None, position_feedback: bool) -> str:
    """The autopilot backend to fly (see :class:`JSBSimModel`)."""
    if requested is None:
        return "python" if position_feedback else "jsbsim"
    if requested not in AUTOPILOT_BACKENDS:
        raise ValueError(
            f"autopilot_backend: expected one of {AUTOPILOT_BACKENDS}, got {requested!r}"
        )
    if requested == "jsbsim" and position_feedback:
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
        self._decimation = JSBSIM_HZ // autopilot_hz
        self._ap_dt = 1.0 / autopilot_hz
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
        self.aircraft: list[JSBSimAircraft] = []
        self.autopilots: list[Autopilot] = []  # the Python backend's
        self.systems: list[AutopilotSystem] = []  # the JSBSim backend's
        self._runs: list[Callable[[], bool]] = []
        self.trim_log: list[str] = []
        self._tick = 0  # JSBSim steps since the reset
        self._raw: list[list[float]] = []
        self._raw_fresh = False  # _raw is the FDMs' current state
        # Failure thresholds in JSBSim units, per aircraft: (min h-agl [ft], stall alpha
        # [rad], min airspeed [ft/s], max |bank| [rad], min pitch, max pitch [rad]).
        self._failure = [
            (
                p.failure.min_agl_m / FT_M,
                p.failure.stall_alpha_rad,
                p.failure.min_speed_fraction * p.envelope.min_speed_mps / FT_M,
                p.failure.max_bank_rad,
                p.failure.min_pitch_rad,
                p.failure.max_pitch_rad,
            )
            for p in self.profiles
        ]
        # (low, high) bounds of (speed, flight-path rate, course rate), shape (N, 3) each
        self._target_bounds: tuple[FloatArray, FloatArray] | None = None
        if envelope is not None:
            lim_el, lim_az = envelope.max_elevation_rate_radps, envelope.max_turn_rate_radps
            self._target_bounds = (
                np.column_stack([envelope.min_speed_mps, -lim_el, -lim_az]),
                np.column_stack([envelope.max_speed_mps, lim_el, lim_az]),
            )
        self._held: Commands | None = None  # the last Commands object given to step()
        self._held_clipped = Commands.zeros(self.n_agents)
        self._held_saturated = np.zeros(self.n_agents, dtype=bool)
        self._targets: list[Targets] = []
        self._dt_checked = math.nan  # the last step length found to be whole JSBSim periods
        self._saturation_stale = True  # last_saturated needs recomputing
        self._tracking_commands: Commands | None = None

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, envelope: Envelope | None, autopilot_backend: str | None = None
    ) -> JSBSimModel:
        """Build the model a scenario asks for (profiles from each agent's ``aircraft``).

        ``autopilot_backend`` is passed on to the constructor.

        Raises
        ------
        InputError
            If an agent has no valid profile or the rates do not fit JSBSim's 120 Hz.
        """
        source = scenario.source if scenario.source is not None else scenario.name
        problems = []
        sim = scenario.simulation
        if sim.autopilot_hz <= 0 or JSBSIM_HZ % sim.autopilot_hz != 0:
            problems.append(
                problem(
                    source,
                    "simulation.autopilot_hz",
                    f"a divisor of {JSBSIM_HZ} (JSBSim's rate)",
                    sim.autopilot_hz,
                )
            )
        if sim.physics_hz <= 0 or JSBSIM_HZ % sim.physics_hz != 0:
            problems.append(
                problem(
                    source,
                    "simulation.physics_hz",
                    f'a divisor of {JSBSIM_HZ} for model = "jsbsim"',
                    sim.physics_hz,
                )
            )
        try:
            profiles = profiles_for_agents(scenario)
        except InputError as err:
            problems.extend(err.problems)
            profiles = []
        if problems:
            raise InputError(problems)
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
            autopilot_backend=autopilot_backend,
        )

    # --- reset --------------------------------------------------------------------------

    def _reset(self, initial: FleetState) -> FleetState:
        self.close()
        log = quiet_jsbsim()
        self._tick = 0
        self.aircraft = []
        self.autopilots = []
        self.systems = []
        on_jsbsim = self.autopilot_backend == "jsbsim"
        # The private model copy is only read while loading: delete it right away.
        with PrivateModels(with_autopilot=on_jsbsim) as models:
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
        trim_points: list[TrimPoint] = []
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
            trim_points.append(
                TrimPoint(
                    speed_mps=trim.airspeed_mps,
                    gamma_rad=trim.gamma_rad,
                    alpha_rad=trim.alpha_rad,
                    throttle=trim.throttle,
                    elevator=0.0,
                    aileron=trim.aileron,
                    rudder=trim.rudder,
                )
            )
        self._raw = [ac.read_raw() for ac in self.aircraft]
        for i, (ac, profile, trim_point) in enumerate(
            zip(self.aircraft, self.profiles, trim_points, strict=True)
        ):
            limits = profile.autopilot_limits()
            if on_jsbsim:
                system = AutopilotSystem(ac.fdm)
                system.engage(
                    self._gains[i],
                    limits,
                    trim_point,
                    self._decimation,
                    1.0 / JSBSIM_HZ,
                    self._airframe(i),
                )
                self.systems.append(system)
            else:
                autopilot = Autopilot(self._gains[i], limits, trim_point)
                autopilot.reset(self._airframe(i))
                self.autopilots.append(autopilot)
        self._runs = [ac.run for ac in self.aircraft]
        self._raw_fresh = True
        self._check_failures()
        state = self._fleet_state(initial.active)
        self._held = None
        self._saturation_stale = True
        self._tracking_commands = Commands(state.speed_mps.copy(), np.zeros((self.n_agents, 3)))
        return state

    # --- stepping -----------------------------------------------------------------------

    def step(self, commands: Commands, dt_s: float) -> FleetState:
        """Hold ``commands`` for ``dt_s`` (a whole number of 1/120 s) and return the new state.

        Same contract as :meth:`FlightModel.step`, with two differences of
        mechanism (not of meaning). Commands are checked (shapes, finite values)
        and clipped to the envelope's static limits (speed range, flight-path and
        turn-rate limits) once per distinct ``Commands`` object, since a planner
        holds one between its ticks. The time-dependent limits (acceleration,
        flight-path range) are applied by the autopilot's reference at the
        autopilot rate; clipping the speed against the lagging airspeed at every
        1/120 s step, as the base class does for the kinematic model, would hold
        the command a hair above the airspeed and never let the aircraft
        accelerate at its limit. ``last_saturated`` is True where any envelope
        limit shaped the command flown during this step.
        """
        if self._state is None:
            raise RuntimeError("FlightModel.reset() must be called before use")
        if commands is not self._held:
            self._hold(commands)
        if dt_s != self._dt_checked:
            n_sub = round(dt_s * JSBSIM_HZ) if math.isfinite(dt_s) else 0
            if n_sub < 1 or abs(n_sub - dt_s * JSBSIM_HZ) > 1e-6:
                raise ValueError(
                    f"dt_s: expected a whole number of JSBSim periods (1/{JSBSIM_HZ} s), got {dt_s}"
                )
            self._dt_checked = dt_s
        state = self._advance(self._held_clipped, dt_s)
        self._state = state
        return state

    def _hold(self, commands: Commands) -> None:
        """Check, clip and convert a new command (once per planner tick)."""
        n = self.n_agents
        check_shape("commands.u_mps", commands.u_mps, (n,))
        check_shape("commands.omega_radps", commands.omega_radps, (n, 3))
        if not (np.isfinite(commands.u_mps).all() and np.isfinite(commands.omega_radps).all()):
            finite = np.isfinite(commands.u_mps) & np.isfinite(commands.omega_radps).all(axis=1)
            bad = int(np.flatnonzero(~finite)[0])
            raise FlightModelFailure("non_finite", bad, "non-finite command reached the dynamics")
        # One (N, 3) table of the flown targets (speed, flight-path rate, course rate),
        # clipped against (N, 3) bounds made once: a handful of numpy calls per tick.
        flown = np.empty((n, 3))
        flown[:, 0] = commands.u_mps
        flown[:, 1:] = commands.omega_radps[:, ELEVATION:]
        if self._target_bounds is not None:
            low, high = self._target_bounds
            clipped = np.minimum(np.maximum(flown, low), high)
            self._held_saturated = (clipped != flown).any(axis=1)
        else:
            clipped = flown
            self._held_saturated = np.zeros(n, dtype=bool)
        u = clipped[:, 0].copy()
        w = np.zeros((n, 3))  # bank rate not flown: bank follows the turn rate
        w[:, ELEVATION:] = clipped[:, 1:]
        if self.envelope is None:
            w[:, BANK] = commands.omega_radps[:, BANK]
        self._held = commands
        self._saturation_stale = True
        self._held_clipped = Commands(u, w)
        rows = clipped.tolist()
        if self.systems:
            for system, (speed, gamma_rate, course_rate) in zip(self.systems, rows, strict=True):
                system.set_targets(speed, gamma_rate, course_rate)
        else:
            self._targets = [Targets(*row) for row in rows]

    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        if commands is not self._held_clipped:  # called directly, not through step()
            self._hold(commands)
            commands = self._held_clipped
        n_sub = round(dt_s * JSBSIM_HZ)
        if self.systems:
            self._run_frames_with_system(n_sub)
        else:
            self._run_frames_with_python(n_sub)
        self._raw = [ac.read_raw() for ac in self.aircraft]
        self._raw_fresh = True
        self._check_failures()
        self._tracking_commands = commands
        # The latest autopilot update governs every JSBSim step until the next one.
        if self.systems:
            env_saturated = [s.envelope_saturated() for s in self.systems]
            self.last_saturated = self._held_saturated | np.array(env_saturated, dtype=bool)
        elif self._saturation_stale:
            env_saturated = [ap.diagnostics.envelope_saturated for ap in self.autopilots]
            self.last_saturated = self._held_saturated | np.array(env_saturated, dtype=bool)
            self._saturation_stale = False
        return self._fleet_state(self.state.active)

    def _run_frames_with_system(self, n_sub: int) -> None:
        """n_sub JSBSim frames of every aircraft; the autopilot runs inside JSBSim."""
        runs = self._runs
        for _ in range(n_sub):
            for run in runs:
                run()
        self._tick += n_sub
        self._raw_fresh = False

    def _run_frames_with_python(self, n_sub: int) -> None:
        """n_sub JSBSim frames of every aircraft, the Python autopilot before every
        ``decimation``-th frame (failures checked there too)."""
        targets = self._targets
        aircraft = self.aircraft
        autopilots = self.autopilots
        for _ in range(n_sub):
            if self._tick % self._decimation == 0:
                if not self._raw_fresh:
                    self._raw = [ac.read_raw() for ac in aircraft]
                    self._check_failures()
                for i, (ac, ap) in enumerate(zip(aircraft, autopilots, strict=True)):
                    out = ap.update(targets[i], self._airframe(i), self._ap_dt)
                    ac.write(out.elevator, out.aileron, out.rudder, out.throttle)
                self._saturation_stale = True
            for ac in aircraft:
                ac.run()
            self._tick += 1
            self._raw_fresh = False

    def _airframe(self, i: int) -> AirframeState:
        raw = self._raw[i]
        north, east, down = self._fast_frame.geodetic_to_ned(raw[0], raw[1], raw[2])
        return AirframeState(
            north_m=north,
            east_m=east,
            down_m=down,
            airspeed_mps=raw[4] * FT_M,
            gamma_rad=raw[5],
            course_rad=wrap_pi(raw[6]),
            bank_rad=raw[7],
            pitch_rad=raw[8],
            p_radps=raw[9],
            q_radps=raw[10],
            r_radps=raw[11],
            alpha_rad=raw[12],
            beta_rad=raw[13],
        )

    def _fleet_state(self, active: np.ndarray) -> FleetState:
        to_ned = self._fast_frame.geodetic_to_ned
        # One array, three views: (north, east, down, bank, gamma, course, airspeed).
        table = np.array(
            [(*to_ned(r[0], r[1], r[2]), r[7], r[5], wrap_pi(r[6]), r[4] * FT_M) for r in self._raw]
        )
        return FleetState(table[:, 0:3], table[:, 3:6], table[:, 6], active.copy())

    def _check_failures(self) -> None:
        for i, system in enumerate(self.systems):
            if system.non_finite():
                raise FlightModelFailure(
                    "non_finite", i, "the autopilot met a NaN or infinite value"
                )
        for i, raw in enumerate(self._raw):
            fail = self._failure[i]
            if not math.isfinite(sum(raw)):  # NaN and +-inf propagate through the sum
                raise FlightModelFailure("non_finite", i, "JSBSim state became NaN or infinite")
            # raw: 3 h-agl-ft, 4 vt-fps, 7 phi, 8 theta, 12 alpha
            if raw[3] < fail[0] or raw[12] > fail[1] or raw[4] < fail[2] or abs(raw[7]) > fail[3]:
                self._raise_failure(i)
            if not fail[4] <= raw[8] <= fail[5]:
                self._raise_failure(i)

    def _raise_failure(self, i: int) -> None:
        """Name the first failed limit of aircraft i (slow path, runs once)."""
        raw = self._raw[i]
        fail = self.profiles[i].failure
        env = self.profiles[i].envelope
        agl_m = raw[3] * FT_M
        if agl_m < fail.min_agl_m:
            raise FlightModelFailure(
                "ground_contact", i, f"height above ground {agl_m:.1f} m < {fail.min_agl_m:g} m"
            )
        alpha, speed = raw[12], raw[4] * FT_M
        if alpha > fail.stall_alpha_rad:
            raise FlightModelFailure(
                "stall",
                i,
                f"angle of attack {math.degrees(alpha):.1f} deg > stall angle "
                f"{math.degrees(fail.stall_alpha_rad):.1f} deg",
            )
        if speed < fail.min_speed_fraction * env.min_speed_mps:
            raise FlightModelFailure(
                "stall",
                i,
                f"airspeed {speed:.1f} m/s < {fail.min_speed_fraction:g} x minimum speed "
                f"{env.min_speed_mps:g} m/s",
            )
        bank, pitch = raw[7], raw[8]
        if abs(bank) > fail.max_bank_rad:
            raise FlightModelFailure(
                "loss_of_control",
                i,
                f"bank {math.degrees(bank):.1f} deg beyond "
                f"{math.degrees(fail.max_bank_rad):.0f} deg",
            )
        raise FlightModelFailure(
            "loss_of_control",
            i,
            f"pitch {math.degrees(pitch):.1f} deg outside "
            f"[{math.degrees(fail.min_pitch_rad):.0f}, {math.degrees(fail.max_pitch_rad):.0f}] deg",
        )

    @property
    def last_tracking(self) -> TrackingDiagnostics | None:
        """What each autopilot aimed at after the last step (None before the reset)."""
        if not (self.autopilots or self.systems) or self._tracking_commands is None:
            return None
        commands = self._tracking_commands
        if self.systems:
            # One read per property and one array: this runs at every log tick.
            rows = np.array([s.tracking_row() for s in self.systems])
            zeros = np.zeros(self.n_agents)
            return TrackingDiagnostics(
                speed_cmd_mps=commands.u_mps.copy(),
                elevation_rate_cmd_radps=commands.omega_radps[:, ELEVATION].copy(),
                azimuth_rate_cmd_radps=commands.omega_radps[:, AZIMUTH].copy(),
                speed_ref_mps=rows[:, 0],
                elevation_ref_rad=rows[:, 1],
                azimuth_ref_rad=rows[:, 2],
                bank_cmd_rad=rows[:, 3],
                cross_track_m=zeros,  # no position feedback in the system
                height_error_m=zeros.copy(),
                envelope_saturated=rows[:, 4] != 0.0,
                control_saturated=rows[:, 5] != 0.0,
            )
        diags = [ap.diagnostics for ap in self.autopilots]
        return TrackingDiagnostics(
            speed_cmd_mps=commands.u_mps.copy(),
            elevation_rate_cmd_radps=commands.omega_radps[:, ELEVATION].copy(),
            azimuth_rate_cmd_radps=commands.omega_radps[:, AZIMUTH].copy(),
            speed_ref_mps=np.array([d.speed_ref_mps for d in diags]),
            elevation_ref_rad=np.array([d.gamma_ref_rad for d in diags]),
            azimuth_ref_rad=np.array([d.course_ref_rad for d in diags]),
            bank_cmd_rad=np.array([d.bank_cmd_rad for d in diags]),
            cross_track_m=np.array([d.cross_track_m for d in diags]),
            height_error_m=np.array([d.height_error_m for d in diags]),
            envelope_saturated=np.array([d.envelope_saturated for d in diags], dtype=bool),
            control_saturated=np.array([d.control_saturated for d in diags], dtype=bool),
        )

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-aircraft tracking diagnostics of the last step, unit-named columns of shape (N,)."""
        tracking = self.last_tracking
        if tracking is None:
            raise RuntimeError("JSBSimModel.reset() must be called before use")
        return tracking.as_columns()

    def close(self) -> None:
        """Drop the FDM instances."""
        self.aircraft = []
        self.autopilots = []
        self.systems = []
        self._runs = []
