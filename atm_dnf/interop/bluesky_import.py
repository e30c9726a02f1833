"""A BlueSky ``.scn`` file -> an atm-dnf :class:`~atm_dnf.scenario.model.Scenario`.

What maps to what (README, "Interoperability"):

- ``CRE acid,type,lat,lon,hdg,alt,spd`` -> one agent: id = callsign, the
  profile from :mod:`atm_dnf.interop.aircraft_types` (or ``--profile``), start
  position from lat/lon/alt, start azimuth from the true heading (converted to
  the scenario frame, :mod:`atm_dnf.interop.frames`), ``speed_mps`` = the true
  airspeed of the CAS or Mach at the start altitude (BlueSky's ISA). Every
  field is required (BlueSky would default the last three).
- ``DEST acid,lat,lon`` or ``ADDWPT acid,lat,lon[,alt]`` -> the goal: the
  destination if there is one (BlueSky puts it at the end of the route), else
  the last waypoint; a position may also be a ``DEFWPT`` name or another
  aircraft's callsign (its start). Intermediate waypoints are dropped (a note).
  Goal altitude: the waypoint's altitude, else the ``ALT`` selected at time
  zero, else the start altitude. Goal azimuth: the direction of the last leg.
- At time zero, ``ALT`` sets the goal altitude (when the goal waypoint has
  none). ``HDG`` and ``SPD`` are autopilot targets in BlueSky, not the state
  it creates (its aircraft start with the CRE heading and speed, checked
  against the real BlueSky): they are read, checked and reported as not
  carried over (the planner chooses headings and speeds). ``LNAV``, ``VNAV``,
  ``ORIG``, ``DIRECT``, ``VS`` are recognised and ignored.
- View and run commands (:data:`IGNORED`) are ignored at any time and listed.
- Anything else (an aircraft command after time zero, a command unknown here,
  a field that cannot be read, a type with no profile) is a problem: one line
  ``FILE: line N: COMMAND TEXT: what was expected``.

The geodetic origin is the centre of the box around every start and goal
(altitude: the middle of their altitude range), the world radius 1.5 x the
largest distance of a start or goal from it rounded up to the next kilometre
(so every centre is strictly inside), the duration twice the longest straight
flight time plus 60 s, rounded up to 10 s. All three are written in the
scenario's header comment.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from atm_dnf.errors import InputError
from atm_dnf.geodesy import LocalFrame
from atm_dnf.interop.aircraft_types import DEFAULT_RADIUS_M, PROTECTED_RADIUS_M, profile_for_type
from atm_dnf.interop.bluesky_units import (
    CASMACH_THRESHOLD_MPS,
    cas_to_tas,
    mach_to_tas,
)
from atm_dnf.interop.frames import azimuth_rad
from atm_dnf.interop.scn_text import (
    ScnCommand,
    ScnValueError,
    looks_like_lat,
    parse_altitude_m,
    parse_heading_deg,
    parse_lat_deg,
    parse_lon_deg,
    parse_speed,
    read_commands,
)
from atm_dnf.scenario.model import (
    AgentSpec,
    PlannerParams,
    Scenario,
    SimulationSettings,
    SurveillanceSettings,
    World,
)

IGNORED = frozenset(
    {
        "PAN", "ZOOM", "FF", "FASTFORWARD", "HOLD", "OP", "DTMULT", "DT", "BENCHMARK",
        "ASAS", "CDMETHOD", "RESO", "RESOOFF", "PRIORULES", "RMETHH", "RMETHV", "RFACH",
        "RFACV", "ZONER", "ZONEDH", "DTLOOK", "DTNOLOOK", "NORESO", "SSD", "TRAIL", "TRAILS",
        "SWRAD", "SYMBOL", "LABEL", "FILTERALT", "SEED", "DATE", "ECHO", "PLUGIN", "PLUGINS",
        "SCEN", "SCENARIO", "SAVEIC", "COLOR", "COLOUR", "BOX", "CIRCLE", "POLY", "POLYALT",
        "POLYGON", "POLYLINE", "LINE", "AREA", "IMPL", "IMPLEMENTATION", "NOISE", "CRELOG",
        "SHOWWPT", "SHOWAPT", "MAP", "ATC", "QUIT", "STOP", "METRIC",
    }
)  # fmt: skip
"""View, run and resolution-setting commands: recognised and ignored at any time."""

IGNORED_AT_ZERO = frozenset({"LNAV", "VNAV", "ORIG", "DIRECT", "VS"})
"""Aircraft commands ignored at time zero (the planner navigates); problems later."""

_CREATE = frozenset({"CRE", "CREATE"})
_HEADING = frozenset({"HDG", "HEADING", "TURN"})
_SPEED = frozenset({"SPD", "SPEED"})


@dataclass
class _Waypoint:
    lat_deg: float
    lon_deg: float
    alt_m: float | None


@dataclass
class _Aircraft:
    callsign: str
    line_no: int
    actype: str
    profile: str
    lat_deg: float
    lon_deg: float
    heading_deg: float
    alt_m: float
    speed: tuple[str, float]
    route: list[_Waypoint] = field(default_factory=list)
    dest: _Waypoint | None = None
    selected_alt_m: float | None = None

    def goal(self) -> _Waypoint:
        if self.dest is not None:
            return self.dest
        return self.route[-1]

    def tas_mps(self) -> float:
        """True airspeed [m/s] as BlueSky's ``vcasormach``: a value in (0.1, 2) is a Mach number."""
        _, value = self.speed
        if 0.1 < value < CASMACH_THRESHOLD_MPS:
            return mach_to_tas(value, self.alt_m)
        return cas_to_tas(value, self.alt_m)


@dataclass(frozen=True)
class ImportResult:
    """An imported scenario and what the import did not carry over.

    Attributes
    ----------
    scenario : Scenario
        Not yet validated by the loader (the CLI writes and validates it).
    header : str
        The header comment: source, origin, radius, duration and how they were chosen.
    ignored : tuple of str
        Names of the recognised and ignored commands, in order of appearance.
    notes : tuple of str
        Other things not carried over (dropped intermediate waypoints, HDG and
        SPD targets).
    """

    scenario: Scenario
    header: str
    ignored: tuple[str, ...]
    notes: tuple[str, ...]


class _Reader:
    """Walks the commands of one file, collecting aircraft and problems."""

    def __init__(self, path: Path, overrides: Mapping[str, str]) -> None:
        self.path = path
        self.overrides = overrides
        self.aircraft: dict[str, _Aircraft] = {}
        self.named: dict[str, _Waypoint] = {}
        self.ignored: list[str] = []
        self.notes: list[str] = []
        self.problems: list[str] = []

    def problem(self, cmd: ScnCommand, what: str) -> None:
        self.problems.append(f"{self.path}: line {cmd.line_no}: {cmd.text}: {what}")

    def feed(self, cmd: ScnCommand) -> None:
        name, args = cmd.name, cmd.args
        if name not in _KNOWN and name in self.aircraft and args:  # "KL204 ALT FL100"
            name, args = args[0].upper(), (cmd.name, *args[1:])
        if name in IGNORED or (name == "ADDWPT" and _is_route_mode(args)):
            self._ignore(name)
            return
        if name not in _KNOWN:
            self.problem(cmd, f"expected a command atm-dnf can map ({', '.join(sorted(_KNOWN))}) "
                         "or a view/run command it ignores")  # fmt: skip
            return
        if cmd.time_s != 0.0:
            self.problem(cmd, f"expected aircraft commands at time 0 only (a time-varying "
                         f"command at {cmd.time_s:g} s cannot be mapped)")  # fmt: skip
            return
        try:
            self._apply(name, args, cmd)
        except ScnValueError as err:
            self.problem(cmd, str(err))

    def _ignore(self, name: str) -> None:
        if name not in self.ignored:
            self.ignored.append(name)

    def _apply(self, name: str, args: tuple[str, ...], cmd: ScnCommand) -> None:
        if name in _CREATE:
            self._create(args, cmd)
        elif name == "DEFWPT":
            _need(args, 3, "DEFWPT name,lat,lon")
            self.named[args[0].upper()] = _Waypoint(
                parse_lat_deg(args[1]), parse_lon_deg(args[2]), None
            )
        elif name in IGNORED_AT_ZERO:
            self._ignore(name)
        else:
            ac = self._target(args)
            if name in ("DEST", "ADDWPT"):
                point, rest = self._position(args[1:], name)
                if name == "DEST":
                    ac.dest = point
                else:
                    if rest:
                        point.alt_m = parse_altitude_m(rest[0])
                    ac.route.append(point)
            elif name == "ALT":
                _need(args, 2, "ALT acid,alt")
                ac.selected_alt_m = parse_altitude_m(args[1])
            elif name in _HEADING:
                _need(args, 2, "HDG acid,hdg")
                parse_heading_deg(args[1])
                self.notes.append(f"{ac.callsign}: {name} {args[1]} (an autopilot target)")
            elif name in _SPEED:
                _need(args, 2, "SPD acid,spd")
                parse_speed(args[1])
                self.notes.append(f"{ac.callsign}: {name} {args[1]} (an autopilot target)")

    def _create(self, args: tuple[str, ...], cmd: ScnCommand) -> None:
        _need(args, 7, "CRE acid,type,lat,lon,hdg,alt,spd (all seven fields)")
        callsign, actype = args[0].upper(), args[1].upper()
        if callsign in self.aircraft:
            raise ScnValueError(f"expected a new callsign, got {callsign} a second time")
        profile = profile_for_type(actype, self.overrides)
        if profile is None:
            raise ScnValueError(
                f"expected an aircraft type with a profile (see atm_dnf/interop/aircraft_types.py) "
                f"or --profile {actype}=NAME, got {actype}"
            )
        self.aircraft[callsign] = _Aircraft(
            callsign=callsign,
            line_no=cmd.line_no,
            actype=actype,
            profile=profile,
            lat_deg=parse_lat_deg(args[2]),
            lon_deg=parse_lon_deg(args[3]),
            heading_deg=parse_heading_deg(args[4]),
            alt_m=parse_altitude_m(args[5]),
            speed=parse_speed(args[6]),
        )

    def _target(self, args: tuple[str, ...]) -> _Aircraft:
        if not args:
            raise ScnValueError("expected a callsign, got nothing")
        ac = self.aircraft.get(args[0].upper())
        if ac is None:
            raise ScnValueError(
                f"expected the callsign of an aircraft created before, got {args[0]}"
            )
        return ac

    def _position(self, args: tuple[str, ...], name: str) -> tuple[_Waypoint, tuple[str, ...]]:
        """A lat,lon pair, a DEFWPT name or a callsign; and the arguments after it."""
        if not args:
            raise ScnValueError(f"expected {name} acid,lat,lon or a named position, got none")
        if looks_like_lat(args[0]):
            _need(args, 2, f"{name} acid,lat,lon")
            return _Waypoint(parse_lat_deg(args[0]), parse_lon_deg(args[1]), None), args[2:]
        key = args[0].upper()
        if key in self.named:
            p = self.named[key]
            return _Waypoint(p.lat_deg, p.lon_deg, None), args[1:]
        if key in self.aircraft:
            a = self.aircraft[key]
            return _Waypoint(a.lat_deg, a.lon_deg, None), args[1:]
        raise ScnValueError(
            f"expected lat,lon, a DEFWPT name or a callsign (BlueSky's navigation database "
            f"is not read), got {args[0]}"
        )


_KNOWN = frozenset(
    {*_CREATE, *_HEADING, *_SPEED, "DEST", "ADDWPT", "ALT", "DEFWPT", *IGNORED_AT_ZERO}
)


def _need(args: tuple[str, ...], count: int, usage: str) -> None:
    if len(args) < count:
        raise ScnValueError(f"expected {usage}, got {len(args)} field(s)")


def _is_route_mode(args: tuple[str, ...]) -> bool:
    """``ADDWPT acid FLYBY|FLYOVER|FLYTURN|TURNRAD ...``: a route setting, not a waypoint."""
    return len(args) >= 2 and args[1].upper().lstrip("-") in {
        "FLYBY", "FLYOVER", "FLYTURN", "TURNRAD", "TURNRADIUS", "TURNSPD", "TURNSPEED",
        "TURNBANK", "TURNHDG", "TURNHDGR",
    }  # fmt: skip


def import_scn(path: str | Path, overrides: Mapping[str, str] | None = None) -> ImportResult:
    """Read a BlueSky scenario file into a Scenario (see the module docstring for the mapping).

    Parameters
    ----------
    path : str or Path
        The ``.scn`` file.
    overrides : mapping of str to str, optional
        BlueSky type -> profile name, applied before the built-in table.

    Raises
    ------
    InputError
        One line per command that cannot be mapped:
        ``FILE: line N: COMMAND TEXT: expected ...``.
    """
    path = Path(path)
    reader = _Reader(path, dict(overrides or {}))
    try:
        commands = read_commands(path)
    except OSError as err:
        raise InputError(
            [f"{path}: expected a readable BlueSky .scn file, got {err.strerror}"]
        ) from None
    except (ScnValueError, UnicodeDecodeError) as err:
        raise InputError([f"{path}: {err}"]) from None
    for cmd in commands:
        reader.feed(cmd)
    for ac in reader.aircraft.values():
        if ac.dest is None and not ac.route:
            reader.problems.append(
                f"{path}: line {ac.line_no}: CRE {ac.callsign}: expected a DEST or ADDWPT "
                "giving this aircraft's goal, got none"
            )
    if not reader.aircraft and not reader.problems:
        reader.problems.append(f"{path}: expected at least one CRE command, got none")
    if reader.problems:
        raise InputError(reader.problems)
    return _build(path, list(reader.aircraft.values()), tuple(reader.ignored), reader.notes)


def _goal_alt_m(ac: _Aircraft) -> float:
    goal = ac.goal()
    if goal.alt_m is not None:
        return goal.alt_m
    return ac.selected_alt_m if ac.selected_alt_m is not None else ac.alt_m


def _round_up(value: float, step: float) -> float:
    return math.ceil(value / step - 1e-9) * step


def _build(
    path: Path, aircraft: list[_Aircraft], ignored: tuple[str, ...], read_notes: list[str]
) -> ImportResult:
    lats = [v for ac in aircraft for v in (ac.lat_deg, ac.goal().lat_deg)]
    lons = [v for ac in aircraft for v in (ac.lon_deg, ac.goal().lon_deg)]
    alts = [v for ac in aircraft for v in (ac.alt_m, _goal_alt_m(ac))]
    frame = LocalFrame(
        round((min(lats) + max(lats)) / 2.0, 6),
        round((min(lons) + max(lons)) / 2.0, 6),
        round((min(alts) + max(alts)) / 2.0, 1),
    )
    agents: list[AgentSpec] = []
    notes = list(read_notes)
    farthest = 0.0
    longest_s = 0.0
    for ac in aircraft:
        goal = ac.goal()
        start = frame.geodetic_to_ned(ac.lat_deg, ac.lon_deg, ac.alt_m)
        end = frame.geodetic_to_ned(goal.lat_deg, goal.lon_deg, _goal_alt_m(ac))
        legs = ac.route[:-1] if ac.dest is None else ac.route
        previous = (
            frame.geodetic_to_ned(legs[-1].lat_deg, legs[-1].lon_deg, ac.alt_m) if legs else start
        )
        if legs:
            notes.append(f"{ac.callsign}: {len(legs)} intermediate waypoint(s) dropped")
        leg = end - previous
        goal_az = math.atan2(float(leg[1]), float(leg[0])) if math.hypot(*leg[:2]) > 0 else 0.0
        tas = ac.tas_mps()
        agents.append(
            AgentSpec(
                id=ac.callsign,
                radius_m=PROTECTED_RADIUS_M.get(ac.profile, DEFAULT_RADIUS_M),
                position_m=(float(start[0]), float(start[1]), float(start[2])),
                attitude_rad=(0.0, 0.0, azimuth_rad(frame, ac.lat_deg, ac.lon_deg, ac.heading_deg)),
                goal_m=(float(end[0]), float(end[1]), float(end[2])),
                goal_attitude_rad=(0.0, goal_az),
                aircraft=ac.profile,
                speed_mps=tas,
            )
        )
        farthest = max(farthest, float(max(math.dist(start, (0, 0, 0)), math.dist(end, (0, 0, 0)))))
        if tas > 0:
            longest_s = max(longest_s, math.dist(start, end) / tas)
    radius = max(1000.0, _round_up(1.5 * farthest, 1000.0))
    duration = max(60.0, _round_up(2.0 * longest_s + 60.0, 10.0))
    scenario = Scenario(
        name=path.stem,
        description=f"Imported from the BlueSky scenario {path.name}",
        world=World(radius, frame.lat0_deg, frame.lon0_deg, frame.h0_m),
        simulation=SimulationSettings(
            model="kinematic",
            speed_policy="flyable",
            duration_s=duration,
            physics_hz=120,
            planner_hz=10,
            autopilot_hz=30,
            log_hz=5,
            stop_when_all_arrived=True,
        ),
        planner=PlannerParams(k=4.0, k_phi=(2.0, 0.5, 1.0)),
        surveillance=SurveillanceSettings(),
        agents=tuple(agents),
    )
    header = _header(path, aircraft, scenario, farthest, longest_s, ignored, notes)
    return ImportResult(scenario, header, ignored, tuple(notes))


def _header(
    path: Path,
    aircraft: list[_Aircraft],
    scenario: Scenario,
    farthest_m: float,
    longest_s: float,
    ignored: tuple[str, ...],
    notes: list[str],
) -> str:
    w = scenario.world
    lines = [
        f"{scenario.name}: imported by atm-dnf from the BlueSky scenario {path.name}.",
        "",
        f"Geodetic origin {w.origin_lat_deg:.6f}, {w.origin_lon_deg:.6f}, {w.origin_alt_m:.1f} m:",
        "the centre of the box around every start and goal (altitude: the middle of their range).",
        f"World radius {w.radius_m:.0f} m: 1.5 x the farthest start or goal "
        f"({farthest_m:.0f} m from the origin), rounded up to 1 km.",
        f"Duration {scenario.simulation.duration_s:.0f} s: twice the longest straight flight "
        f"({longest_s:.0f} s) plus 60 s, rounded up to 10 s.",
        "Speeds are true airspeeds of the file's CAS or Mach at the start altitude",
        "(BlueSky's ISA);",
        "headings are converted from true heading at each aircraft to the origin's NED frame.",
        "Aircraft: "
        + ", ".join(f"{ac.callsign} ({ac.actype} -> {ac.profile})" for ac in aircraft)
        + ".",
    ]
    if ignored:
        lines.append("Ignored commands: " + ", ".join(ignored) + ".")
    lines += [f"Not carried over: {note}." for note in notes]
    return "\n".join(lines)
