"""The in-memory scenario: frozen dataclasses, SI units and radians, NED frame.

Files are turned into these by :mod:`atm_dnf.scenario.loader` (which validates
everything first); nothing downstream re-checks user input. Field names follow
the TOML keys of ``schema_version = 1`` except that ``*_deg`` keys become
``*_rad`` fields here.

Every default of a scenario setting is declared here and nowhere else: the
planners, the baselines, the capture rule and the generators read them from
these dataclasses (``PlannerParams()`` is the paper's parameter set).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

MAVLINK_MAX_FLEET = 199
"""Most aircraft that MAVLink surveillance carries.

MAVLink's system id is one byte and 0 addresses everyone, so a transmitter
is 1..255. Aircraft k of the fleet (from 0) has system id k + 1 (and the
made-up ICAO address ``0xA80000 + id``), so the fleet takes 1..N; ids
200..255 are left to transmitters outside the fleet, such as a ghost
intruder (default ``system_id = 200``). The same limit is
``atm_dnf.surveillance.mavlink_surveillance.MAX_FLEET`` (which should import
it from here); the scenario checks enforce it before any run.
"""


@dataclass(frozen=True)
class World:
    """Spherical workspace and geodetic origin of the local NED frame."""

    radius_m: float
    origin_lat_deg: float = 37.62
    origin_lon_deg: float = -122.38
    origin_alt_m: float = 3000.0


@dataclass(frozen=True)
class SimulationSettings:
    """Which model, which policy, how long, at which rates.

    All rates [Hz] divide ``physics_hz`` exactly (checked by the loader).
    """

    model: str = "kinematic"  # "kinematic" | "jsbsim"
    speed_policy: str = "paper"  # "paper" | "flyable"
    duration_s: float = 20.0
    physics_hz: int = 1000
    planner_hz: int = 1000
    log_hz: int = 50
    autopilot_hz: int = 30
    seed: int = 0
    after_capture: str = "leave"  # "leave" | "continue" (flyable policy)
    # None: 0.02 world radii (paper policy) or the capture radius (flyable policy)
    arrival_radius_m: float | None = None
    arrival_angle_deg: float = 10.0  # elevation and azimuth tolerance of "arrived"
    stop_when_all_arrived: bool = False
    # model = "jsbsim": where the autopilot runs, "jsbsim" (a JSBSim <system>) or "python"
    # (the laws compiled for the fleet); None: "jsbsim", or "python" if a profile asks for
    # position feedback
    autopilot_backend: str | None = None


@dataclass(frozen=True)
class PlannerParams:
    """Dimensionless DNF parameters (positions divided by ``World.radius_m``).

    See ``docs/dnf-math.md`` for the meaning of every symbol.
    """

    resolver: str = "dnf"  # "dnf" | "none" (straight to goal) | "mvp" (Modified Voltage Potential)
    collision_form: str = "product"  # "product" | "relations"
    k: float = 2.0
    eps_nh: float = 0.05
    X: float = 0.05
    Y: float = 0.05
    k_u: float = 1.0
    k_z: float = 1.0
    k_phi: tuple[float, float, float] = (2.0, 2.0, 2.0)
    eps: float = 0.05
    sensing_radius_m: float | None = None
    relation_lambda: float = 1.0
    relation_h: float = 1.0
    max_relation_neighbours: int = 6
    f_form: str = "cubic"  # "cubic" | "quintic"
    workspace_form: str = "paper"  # "paper" | "smooth"
    u_bound: float = 5.0  # [world radii / s] bound on |u| (guard for P -> 0)
    capture_radius_m: float | None = None  # flyable policy; default from the profile
    capture_heading_deg: float = 45.0  # flyable policy: azimuth tolerance at capture
    # baselines (atm_dnf/planners/baselines.py): resolver = "none" | "mvp"
    cruise_speed: float = 0.5  # [world radii / s] baseline speed of an agent starting at rest
    approach_gain_hz: float = 4.0  # [1/s] baselines fly at most gain x distance to the goal
    mvp_lookahead_s: float = 300.0  # [s] MVP conflict detection look-ahead (BlueSky default)
    mvp_resolution_factor: float = 1.05  # MVP resolves to this factor x protected zone
    mvp_rpz_m: float | None = None  # [m] MVP horizontal protected radius; None = r_i + r_j
    mvp_hpz_m: float | None = None  # [m] MVP vertical protected half-height; None = r_i + r_j
    mvp_vertical: bool = False  # MVP resolves vertically too (BlueSky default: horizontal only)


@dataclass(frozen=True)
class BurstLoss:
    """Two-state Gilbert-Elliott loss model (per sender-receiver link)."""

    p_good_to_bad: float = 0.0
    p_bad_to_good: float = 1.0
    drop_prob_bad: float = 1.0


@dataclass(frozen=True)
class IntruderSpec:
    """A transmitter of spoofed surveillance traffic.

    ``kind = "ghost"`` broadcasts a non-existent aircraft flying from
    ``position_m`` with ``velocity_mps``; ``kind = "false_position"`` forges
    the messages of the real aircraft ``target`` with its position offset by
    ``offset_m``. The intruder does not know the signing key.
    """

    kind: str
    system_id: int = MAVLINK_MAX_FLEET + 1  # 200, the first id outside any fleet
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target: str | None = None
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_s: float = 0.0
    rate_hz: float = 2.0


@dataclass(frozen=True)
class SurveillanceSettings:
    """How state reaches the other aircraft."""

    kind: str = "ideal"  # "ideal" | "mavlink"
    message: str = "ADSB_VEHICLE"  # | "GLOBAL_POSITION_INT"
    rate_hz: float = 2.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    drop_prob: float = 0.0
    burst: BurstLoss | None = None
    position_noise_m: float = 0.0
    velocity_noise_mps: float = 0.0
    range_m: float = float("inf")
    max_age_s: float = 5.0
    dead_reckoning: bool = True
    signing: bool = False
    key_passphrase: str = ""
    transport: str = "memory"  # "memory" | "udp"
    intruders: tuple[IntruderSpec, ...] = ()


@dataclass(frozen=True)
class AgentSpec:
    """One aircraft: its start, its goal, its size and airframe.

    Attributes
    ----------
    id : str
        Unique name.
    radius_m : float
        Protected radius [m]; the clearance of a pair is the sum.
    position_m : tuple of 3 floats
        Start position, NED [m].
    attitude_rad : tuple of 3 floats
        Start (bank, elevation, azimuth) [rad].
    goal_m : tuple of 3 floats
        Goal position, NED [m].
    goal_attitude_rad : tuple of 2 floats
        Goal (elevation, azimuth) [rad].
    aircraft : str or None
        Profile name in ``aircraft/`` (required for jsbsim and flyable).
    speed_mps : float or None
        Initial speed [m/s] (jsbsim, flyable); None = profile cruise speed,
        or 0 for the paper's kinematic law.
    """

    id: str
    radius_m: float
    position_m: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]
    goal_m: tuple[float, float, float]
    goal_attitude_rad: tuple[float, float]
    aircraft: str | None = None
    speed_mps: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated encounter scenario."""

    name: str
    world: World
    simulation: SimulationSettings
    planner: PlannerParams
    surveillance: SurveillanceSettings
    agents: tuple[AgentSpec, ...]
    description: str = ""
    schema_version: int = 1
    source: Path | None = field(default=None, compare=False)

    @property
    def n_agents(self) -> int:
        """Number of aircraft N."""
        return len(self.agents)

    def with_overrides(
        self,
        *,
        model: str | None = None,
        seed: int | None = None,
        speed_policy: str | None = None,
    ) -> Scenario:
        """Copy with selected simulation settings replaced (CLI overrides)."""
        sim = self.simulation
        if model is not None:
            sim = replace(sim, model=model)
        if seed is not None:
            sim = replace(sim, seed=seed)
        if speed_policy is not None:
            sim = replace(sim, speed_policy=speed_policy)
        return replace(self, simulation=sim)
