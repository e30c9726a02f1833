"""Baseline resolvers in the DNF's harness: "none" and the Modified Voltage Potential.

Both implement the :class:`~atm_dnf.planners.observation.Planner` protocol: commands
are a function of each agent's own row of the :class:`Observation` (its own
state and goal, its received tracks), vectorised over the agent axis and
never reduced across it. They produce the paper's command (u, omega) by
first-order tracking of a reference direction:

    omega_elevation = -k_phi2 * wrap(elevation - elevation_ref)
    omega_azimuth   = -k_phi3 * wrap(azimuth - azimuth_ref)
    omega_bank      = -k_phi1 * (bank - atan(u cos(elevation) omega_azimuth / g))

(the bank reference is that of a coordinated turn), with the planner's
``k_phi`` gains.

Speed. The baselines keep each aircraft's own speed ``s`` (its current
speed; ``cruise_speed`` world radii per second for an aircraft at rest) and
slow down near the goal: ``u = min(s, approach_gain_hz * |q - q_goal|)``,
clipped to the speed envelope under the ``flyable`` policy; under the
``paper`` policy the distance is taken along the own forward axis and ``u``
may reverse (as the paper's law does), so an aircraft parks on its goal. An aircraft that
flies "none" therefore keeps the speed its scenario gave it, so generated
encounters (closing speed, time to closest approach) happen as designed.

"none": the reference direction points at the goal, or rather at an aim point
behind it on its goal heading (``APPROACH_LEAD`` times the distance), so that
an aircraft pushed off its straight line arrives along the goal heading; in
the slow-down zone the goal heading itself takes over.

"mvp": the Modified Voltage Potential of Hoekstra et al. as implemented in
BlueSky (``bluesky/traffic/asas/mvp.py`` with the state-based detection of
``statebased.py``), adapted to this harness:

* conflicts are detected from the received tracks with straight-line
  extrapolation: horizontal closest approach inside the protected radius
  ``R`` (default ``r_i + r_j``), vertical overlap inside the half-height
  ``H`` (default ``r_i + r_j``), entry within ``mvp_lookahead_s`` and not
  yet over;
* conflicts are predicted for the aircraft's *nominal* velocity
  ``s * e_goal`` (straight to its goal at its own speed) against the
  intruders' received velocities;
* for each conflict the MVP resolution velocity pushes the predicted
  closest-approach point out to ``mvp_resolution_factor * R`` (BlueSky's
  ``resofach``, with its "erratum" correction and head-on rule), and,
  when ``mvp_vertical`` is set, the vertical component of BlueSky
  (halved: cooperative resolution); the contributions are summed;
* the resolution is added to the nominal velocity and only its
  *direction* is flown (BlueSky's heading mode plus, optionally, vertical
  speed): the speed stays the aircraft's own, as above.

Predicting from the nominal rather than the current velocity makes the law
stateless yet steady: BlueSky adds the resolution to the current velocity
and keeps it until a "resume navigation" rule (with memory of the conflict
pairs) sends the aircraft back to its route; here the resolution lasts
exactly as long as the direct route to the goal is in conflict.

The planners run the compiled kernels of :mod:`atm_dnf.planners.baseline_kernels`; the
numpy functions below are their test oracle (``oracle_plan``).

Where BlueSky would divide by zero (both aircraft level, equal altitudes:
its vertical rule moves both the same way) the vertical push is directed away
from the intruder; time to closest approach is floored at 1e-6 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atm_dnf.planners import baseline_kernels as bk
from atm_dnf.planners.observation import Observation, PlanOutput
from atm_dnf.scenario.model import PlannerParams, Scenario
from atm_dnf.state import AZIMUTH, BANK, ELEVATION, FloatArray, forward_unit_vector, wrap_angle

G_MPS2 = 9.80665
"""[m/s^2] standard gravity (coordinated-turn bank reference)."""

APPROACH_LEAD = 0.5
"""[-] aim point behind the goal, as a fraction of the distance (arrive along the goal heading)."""

_TCPA_FLOOR_S = bk.TCPA_FLOOR_S  # [s] keeps MVP's 1/|t_cpa| finite during an intrusion
_HEAD_ON_FRACTION = bk.HEAD_ON_FRACTION  # BlueSky's head-on floor relative to its zone


@dataclass(frozen=True)
class BaselineSettings:
    """Parameters shared by both baselines.

    Attributes
    ----------
    world_radius_m : float
        Workspace radius [m] (scales ``cruise_speed``).
    speed_policy : str
        ``"paper"`` or ``"flyable"``.
    k_phi : tuple of 3 floats
        Angle tracking gains (bank, elevation, azimuth) [1/s].
    cruise_speed_mps : float
        Speed of an agent at rest [m/s].
    approach_gain_hz : float
        ``u <= gain * distance to goal`` [1/s].
    """

    world_radius_m: float
    speed_policy: str
    k_phi: tuple[float, float, float]
    cruise_speed_mps: float
    approach_gain_hz: float

    @staticmethod
    def from_scenario(scenario: Scenario) -> BaselineSettings:
        """From the scenario's world, policy and ``[planner]`` table."""
        p = scenario.planner
        return BaselineSettings(
            world_radius_m=scenario.world.radius_m,
            speed_policy=scenario.simulation.speed_policy,
            k_phi=(float(p.k_phi[0]), float(p.k_phi[1]), float(p.k_phi[2])),
            cruise_speed_mps=p.cruise_speed * scenario.world.radius_m,
            approach_gain_hz=p.approach_gain_hz,
        )


def own_speed(obs: Observation, settings: BaselineSettings) -> FloatArray:
    """Forward speed command [m/s], shape (M,): own speed, slowed near the goal.

    ``s`` is the own speed (``cruise_speed`` at rest). Paper policy: ``u =
    clip(k d_along, -s, s)`` with ``d_along`` the distance to the goal along
    the own forward axis (the paper's law may reverse, so an aircraft that
    overshot backs into its goal); flyable policy: ``u = min(s, k |d|)``
    clipped to the speed envelope (forward only; capture ends the flight).
    """
    s = np.abs(obs.speed_mps)
    s = np.where(s > 0.0, s, settings.cruise_speed_mps)
    d = obs.goal_m - obs.position_m
    k = settings.approach_gain_hz
    if settings.speed_policy == "flyable":
        u = np.minimum(s, k * np.linalg.norm(d, axis=1))
        lo = np.where(np.isfinite(obs.min_speed_mps), obs.min_speed_mps, 0.0)
        hi = np.where(np.isfinite(obs.max_speed_mps), obs.max_speed_mps, np.inf)
        return np.clip(u, lo, hi)
    forward = forward_unit_vector(
        obs.orientation_rad[:, ELEVATION], obs.orientation_rad[:, AZIMUTH]
    )
    return np.clip(k * np.einsum("md,md->m", forward, d), -s, s)


def goal_direction(obs: Observation, blend_m: FloatArray) -> FloatArray:
    """Unit vectors of the route to the goal, shape (M, 3).

    The aim point lies behind the goal on its goal heading, at
    ``APPROACH_LEAD`` times the current distance: ``a = q_goal - c |q_goal - q|
    J_goal`` with ``J_goal = J(goal attitude)``. An aircraft on the
    goal-heading line flies straight; one off it curves in to arrive along
    the goal heading. Within ``blend_m`` of the goal the direction blends
    linearly into ``J_goal`` itself (at the goal the aim point is undefined).

    Parameters
    ----------
    obs : Observation
    blend_m : ndarray, shape (M,)
        Distance below which the goal heading takes over [m] (> 0).
    """
    d = obs.goal_m - obs.position_m
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    j_goal = forward_unit_vector(obs.goal_attitude_rad[:, 0], obs.goal_attitude_rad[:, 1])
    aim = d - APPROACH_LEAD * dist * j_goal
    n = np.linalg.norm(aim, axis=1, keepdims=True)
    aim = aim / np.where(n > 0.0, n, 1.0)
    w = np.clip(dist / blend_m[:, None], 0.0, 1.0)
    mixed = w * aim + (1.0 - w) * j_goal
    m = np.linalg.norm(mixed, axis=1, keepdims=True)
    return np.where(m > 1e-9, mixed / np.where(m > 0.0, m, 1.0), j_goal)


def approach_radius_m(obs: Observation) -> FloatArray:
    """[m] distance below which the goal heading takes over: twice the own protected radius."""
    return 2.0 * obs.radius_m


def track_direction(
    obs: Observation, direction: FloatArray, u_mps: FloatArray, k_phi: tuple[float, float, float]
) -> FloatArray:
    """First-order tracking of unit ``direction`` (M, 3): Euler angle rates (M, 3) [rad/s]."""
    horizontal = np.hypot(direction[:, 0], direction[:, 1])
    el_ref = np.arctan2(-direction[:, 2], horizontal)
    az_ref = np.where(
        horizontal > 0.0,
        np.arctan2(direction[:, 1], direction[:, 0]),
        obs.orientation_rad[:, AZIMUTH],
    )
    angles = obs.orientation_rad
    omega = np.empty_like(angles)
    omega[:, ELEVATION] = -k_phi[1] * wrap_angle(angles[:, ELEVATION] - el_ref)
    omega[:, AZIMUTH] = -k_phi[2] * wrap_angle(angles[:, AZIMUTH] - az_ref)
    bank_ref = np.arctan(u_mps * np.cos(angles[:, ELEVATION]) * omega[:, AZIMUTH] / G_MPS2)
    omega[:, BANK] = -k_phi[0] * wrap_angle(angles[:, BANK] - bank_ref)
    return omega


def baseline_parameters(settings: BaselineSettings, mvp: MVPSettings | None) -> FloatArray:
    """The parameter array ``bp`` of :func:`atm_dnf.planners.baseline_kernels.baseline_kernel`.

    ``mvp`` None: the "none" resolver.
    """
    bp = np.zeros(bk.N_BASELINE_PARAMS)
    bp[bk.B_K_PHI1], bp[bk.B_K_PHI2], bp[bk.B_K_PHI3] = settings.k_phi
    bp[bk.B_CRUISE] = settings.cruise_speed_mps
    bp[bk.B_APPROACH_GAIN] = settings.approach_gain_hz
    bp[bk.B_FLYABLE] = settings.speed_policy == "flyable"
    bp[bk.B_LEAD] = APPROACH_LEAD
    bp[bk.B_G] = G_MPS2
    if mvp is not None:
        bp[bk.B_MVP] = 1.0
        bp[bk.B_LOOKAHEAD] = mvp.lookahead_s
        bp[bk.B_RESOLUTION_FACTOR] = mvp.resolution_factor
        bp[bk.B_RPZ] = np.nan if mvp.rpz_m is None else mvp.rpz_m
        bp[bk.B_HPZ] = np.nan if mvp.hpz_m is None else mvp.hpz_m
        bp[bk.B_VERTICAL] = mvp.vertical
    return bp


def _compiled(obs: Observation, bp: FloatArray) -> PlanOutput:
    m = obs.n_agents
    u = np.empty(m)
    omega = np.empty((m, 3))
    bk.baseline_kernel(
        obs.position_m,
        obs.orientation_rad,
        obs.speed_mps,
        obs.radius_m,
        obs.goal_m,
        obs.goal_attitude_rad,
        obs.nbr_indptr,
        obs.nbr_position_m,
        obs.nbr_radius_m,
        obs.nbr_velocity_mps,
        obs.min_speed_mps,
        obs.max_speed_mps,
        bp,
        u,
        omega,
    )
    return _output(u, omega)


def _output(u: FloatArray, omega: FloatArray) -> PlanOutput:
    m = u.shape[0]
    return PlanOutput(
        u_mps=u,
        omega_radps=omega,
        phi=np.full(m, np.nan),
        lyapunov_terms=np.full(m, np.nan),
        guard_active=np.zeros(m, dtype=bool),
    )


@dataclass(frozen=True)
class StraightToGoal:
    """Resolver ``"none"``: every aircraft flies straight to its goal, ignoring traffic."""

    settings: BaselineSettings

    @property
    def neighbour_radius_m(self) -> float | None:
        """0: ignores traffic, so no track matters."""
        return 0.0

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands of the M agents of ``obs`` (row i from row i only), compiled."""
        return _compiled(obs, baseline_parameters(self.settings, None))

    def oracle_plan(self, obs: Observation) -> PlanOutput:
        """The same commands from the numpy functions of this module (the test oracle)."""
        u = own_speed(obs, self.settings)
        to_goal = goal_direction(obs, approach_radius_m(obs))
        omega = track_direction(obs, to_goal, u, self.settings.k_phi)
        return _output(u, omega)


@dataclass(frozen=True)
class MVPSettings:
    """Parameters of the Modified Voltage Potential (see the module docstring).

    No defaults here: the scenario's ``[planner]`` table declares them (build
    with :meth:`from_params`).

    Attributes
    ----------
    lookahead_s : float
        Conflict look-ahead [s].
    resolution_factor : float
        BlueSky's ``resofach`` / ``resofacv``.
    rpz_m, hpz_m : float or None
        Protected radius and half-height [m]; None = ``r_i + r_j`` per pair.
    vertical : bool
        Use MVP's vertical resolution component.
    """

    lookahead_s: float
    resolution_factor: float
    rpz_m: float | None
    hpz_m: float | None
    vertical: bool

    @staticmethod
    def from_params(p: PlannerParams) -> MVPSettings:
        """From the ``mvp_*`` keys of ``[planner]``."""
        return MVPSettings(
            lookahead_s=p.mvp_lookahead_s,
            resolution_factor=p.mvp_resolution_factor,
            rpz_m=p.mvp_rpz_m,
            hpz_m=p.mvp_hpz_m,
            vertical=p.mvp_vertical,
        )


def mvp_resolution(obs: Observation, v_own_mps: FloatArray, mvp: MVPSettings) -> FloatArray:
    """Summed MVP resolution velocity of each agent, NED [m/s], shape (M, 3).

    Parameters
    ----------
    obs : Observation
        M agents with their neighbour lists (E entries in all). Neighbour
        velocities are those of the received tracks.
    v_own_mps : ndarray, shape (M, 3)
        The own velocity the conflicts are predicted for [m/s] (the
        planner passes its nominal, goal-pointing velocity).
    mvp : MVPSettings
    """
    v_own = np.asarray(v_own_mps, dtype=float)
    agent = obs.entry_agent()  # (E,): whose list each entry is in
    clearance = obs.radius_m[agent] + obs.nbr_radius_m  # (E,)
    rpz = clearance if mvp.rpz_m is None else np.full_like(clearance, mvp.rpz_m)
    hpz = clearance if mvp.hpz_m is None else np.full_like(clearance, mvp.hpz_m)
    # intruder position and velocity relative to own (NED), one row per list entry
    drel = obs.nbr_position_m - obs.position_m[agent]
    vrel = obs.nbr_velocity_mps - v_own[agent]
    # --- state-based conflict detection (horizontal CPA, vertical crossing) ---
    dist2 = np.sum(drel[..., :2] ** 2, axis=-1)
    dist = np.sqrt(dist2)
    vrel2 = np.sum(vrel[..., :2] ** 2, axis=-1)
    vrel2_safe = np.where(vrel2 > 0.0, vrel2, 1.0)
    tcpa = np.where(vrel2 > 0.0, -np.sum(drel[..., :2] * vrel[..., :2], axis=-1) / vrel2_safe, 0.0)
    dcpa2 = np.where(vrel2 > 0.0, np.abs(dist2 - tcpa**2 * vrel2), dist2)
    horizontal = dcpa2 < rpz**2
    half_in = np.sqrt(np.maximum(0.0, rpz**2 - dcpa2)) / np.sqrt(vrel2_safe)
    t_in_h = np.where(vrel2 > 0.0, tcpa - half_in, -np.inf)
    t_out_h = np.where(vrel2 > 0.0, tcpa + half_in, np.inf)
    up_rel = -drel[..., 2]  # intruder height above own [m]
    vs_rel = -vrel[..., 2]  # intruder climb rate relative to own [m/s]
    moving_v = np.abs(vs_rel) > 0.0
    vs_safe = np.where(moving_v, vs_rel, 1.0)
    t_a = (up_rel - hpz) / -vs_safe
    t_b = (up_rel + hpz) / -vs_safe
    overlap = np.abs(up_rel) < hpz
    t_in_v = np.where(moving_v, np.minimum(t_a, t_b), np.where(overlap, -np.inf, np.inf))
    t_out_v = np.where(moving_v, np.maximum(t_a, t_b), np.where(overlap, np.inf, -np.inf))
    t_in = np.maximum(t_in_h, t_in_v)
    t_out = np.minimum(t_out_h, t_out_v)
    conflict = horizontal & (t_in <= t_out) & (t_out > 0.0) & (t_in < mvp.lookahead_s)
    # --- MVP horizontal resolution ---
    r_res = mvp.resolution_factor * rpz
    dcpa = drel[..., :2] + vrel[..., :2] * tcpa[..., None]  # (M, K, 2)
    dabs = np.linalg.norm(dcpa, axis=-1)
    intrusion = r_res - dabs
    floor = _HEAD_ON_FRACTION * rpz
    head_on = dabs <= floor
    dist_safe = np.where(dist > 0.0, dist, 1.0)
    # head-on: push sideways, perpendicular to the line of sight (same rule seen from both)
    side = (
        np.stack([-drel[..., 1], drel[..., 0]], axis=-1) / dist_safe[..., None] * floor[..., None]
    )
    dcpa = np.where(head_on[..., None], side, dcpa)
    dabs = np.where(head_on, floor, dabs)
    outside = (r_res < dist) & (dabs < dist)
    ratio_r = np.clip(r_res / dist_safe, -1.0, 1.0)
    ratio_d = np.clip(dabs / dist_safe, -1.0, 1.0)
    erratum = np.cos(np.arcsin(ratio_r) - np.arcsin(ratio_d))
    erratum = np.where(outside & (erratum > 0.0), erratum, 1.0)
    push = np.where(outside, r_res / erratum - dabs, intrusion)
    abs_t = np.maximum(np.abs(tcpa), _TCPA_FLOOR_S)
    dv_h = (push / (abs_t * dabs))[..., None] * dcpa  # (M, K, 2)
    dv = np.zeros(drel.shape)
    dv[..., :2] = dv_h
    if mvp.vertical:
        h_res = mvp.resolution_factor * hpz
        t_los = np.maximum(t_in, _TCPA_FLOOR_S)
        t_solve = np.where(moving_v, np.abs(up_rel / vs_safe), t_los)
        i_v = np.where(moving_v, h_res, h_res - np.abs(up_rel))
        slow = t_solve > mvp.lookahead_s
        t_solve = np.maximum(np.where(slow, t_los, t_solve), _TCPA_FLOOR_S)
        i_v = np.where(slow, h_res, i_v)
        away = np.where(
            up_rel != 0.0,
            np.sign(up_rel),
            np.where(drel[..., 0] != 0.0, np.sign(drel[..., 0]), np.sign(drel[..., 1])),
        )
        direction = np.where(moving_v, -np.sign(vs_rel), away)
        dv[..., 2] = 0.5 * (i_v / t_solve) * direction  # halved: both aircraft resolve
    # the pushes are (north, east, up) towards the intruder's CPA position; own resolution is
    # minus their sum over its conflicts (BlueSky: dv1 -= dv_mvp), then up -> NED z (down)
    dv = np.where(conflict[..., None], dv, 0.0)
    m = obs.n_agents
    resolution = np.empty((m, 3))
    for c in range(3):  # sum over each agent's conflicts, entry by entry
        resolution[:, c] = -np.bincount(agent, weights=dv[:, c], minlength=m)
    resolution[:, 2] = -resolution[:, 2]
    return resolution


@dataclass(frozen=True)
class ModifiedVoltagePotential:
    """Resolver ``"mvp"``: BlueSky's Modified Voltage Potential (see the module docstring)."""

    settings: BaselineSettings
    mvp: MVPSettings

    @property
    def neighbour_radius_m(self) -> float | None:
        """None: MVP's look-ahead reaches any track."""
        return None

    def plan(self, obs: Observation) -> PlanOutput:
        """Commands of the M agents of ``obs`` (row i from row i only), compiled."""
        return _compiled(obs, baseline_parameters(self.settings, self.mvp))

    def oracle_plan(self, obs: Observation) -> PlanOutput:
        """The same commands from the numpy functions of this module (the test oracle)."""
        u = own_speed(obs, self.settings)
        to_goal = goal_direction(obs, approach_radius_m(obs))
        nominal = np.abs(u)[:, None] * to_goal
        v = nominal + mvp_resolution(obs, nominal, self.mvp)
        n = np.linalg.norm(v, axis=1, keepdims=True)
        direction = np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), to_goal)
        omega = track_direction(obs, direction, u, self.settings.k_phi)
        return _output(u, omega)


def make_baseline_planner(scenario: Scenario) -> StraightToGoal | ModifiedVoltagePotential:
    """The baseline named by ``scenario.planner.resolver`` (``"none"`` or ``"mvp"``)."""
    settings = BaselineSettings.from_scenario(scenario)
    resolver = scenario.planner.resolver
    if resolver == "none":
        return StraightToGoal(settings)
    if resolver == "mvp":
        return ModifiedVoltagePotential(settings, MVPSettings.from_params(scenario.planner))
    raise ValueError(f"not a baseline resolver: {resolver!r}")
