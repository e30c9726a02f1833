"""The FlightModel interface shared by the kinematic and the JSBSim model.

A template method, like scipy's ``OdeSolver``: the public :meth:`FlightModel.reset`
and :meth:`FlightModel.step` do the bookkeeping and are never overridden (a
subclass that defines either is refused when its class is created); models
implement hooks only:

========================  ====================================================
hook                      called by ``step``
========================  ====================================================
``_hold(commands)``       once per distinct ``Commands`` object, after its
                          shapes and values were checked (a planner holds one
                          object between its ticks, so this runs at the planner
                          rate: the place for per-command work)
``_check_step(dt_s)``     once per distinct step length, after it was found
                          positive and finite (model-specific rules)
``_advance(commands,      every step: advance the fleet; the base then checks
dt_s)``                   the new state for NaN and infinity
========================  ====================================================

plus ``_reset(initial)`` (called by ``reset``). A model clips commands to its
envelope in its own hooks, because where a limit applies is the model's
business: the kinematic model clips against its state at every step
(:func:`clip_to_envelope`), the JSBSim model clips the static limits once per
held command and lets its autopilot apply the time-dependent ones. Either sets
:attr:`FlightModel.last_saturated`. A ``Commands`` object is a value: once
given to ``step`` its arrays must not be changed in place. The same contract
test suite (``tests/test_flight_model_contract.py``) runs on every subclass.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, final

import numpy as np

from atm_dnf.state import (
    AZIMUTH,
    BANK,
    ELEVATION,
    BoolArray,
    Commands,
    Envelope,
    FleetState,
    FloatArray,
    check_shape,
)


class FlightModelFailure(RuntimeError):
    """A simulated aircraft failed (trim, stall, loss of control, ground, NaN).

    Parameters
    ----------
    kind : str
        One of ``trim_failure``, ``stall``, ``loss_of_control``,
        ``ground_contact``, ``non_finite``.
    agent : int
        Index of the aircraft that failed.
    detail : str
        Human-readable reason.
    """

    def __init__(self, kind: str, agent: int, detail: str) -> None:
        super().__init__(f"{kind} (agent index {agent}): {detail}")
        self.kind = kind
        self.agent = agent
        self.detail = detail


@dataclass(frozen=True)
class ClippedCommands:
    """Commands after envelope clipping, and which limits were hit.

    Attributes
    ----------
    commands : Commands
        The clipped commands actually flown.
    saturated : ndarray of bool, shape (N,)
        True where any limit changed the command.
    """

    commands: Commands
    saturated: BoolArray


def _clip(x: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray:
    """``np.clip(x, low, high)`` (the same values, NaN included), without its Python
    wrappers, which cost several times the arithmetic on arrays of a few aircraft."""
    return np.minimum(np.maximum(x, low), high)


def clip_to_envelope(
    commands: Commands, state: FleetState, envelope: Envelope, dt_s: float
) -> ClippedCommands:
    """Clip commands so that the next state stays inside the envelope.

    Speed is limited to ``[min_speed, max_speed]`` and to the acceleration
    limit over ``dt_s``; elevation and azimuth rates to their rate limits;
    the elevation rate further so that elevation stays within
    ``[-max_descent, max_climb]``; the bank rate so that bank stays within
    ``max_bank``.

    Parameters
    ----------
    commands : Commands
        Requested commands, N aircraft.
    state : FleetState
        Current state, N aircraft.
    envelope : Envelope
        Limits, N aircraft.
    dt_s : float
        Step over which the command is held [s].
    """
    u = commands.u_mps
    dv = envelope.max_accel_mps2 * dt_s
    u_c = _clip(
        _clip(u, state.speed_mps - dv, state.speed_mps + dv),
        envelope.min_speed_mps,
        envelope.max_speed_mps,
    )
    w = commands.omega_radps.copy()
    el = state.orientation_rad[:, ELEVATION]
    bank = state.orientation_rad[:, BANK]
    lim_az = envelope.max_turn_rate_radps
    w[:, AZIMUTH] = _clip(w[:, AZIMUTH], -lim_az, lim_az)
    lim_el = envelope.max_elevation_rate_radps
    w[:, ELEVATION] = _clip(
        _clip(w[:, ELEVATION], -lim_el, lim_el),
        (-envelope.max_descent_rad - el) / dt_s,
        (envelope.max_climb_rad - el) / dt_s,
    )
    w[:, BANK] = _clip(
        w[:, BANK], (-envelope.max_bank_rad - bank) / dt_s, (envelope.max_bank_rad - bank) / dt_s
    )
    saturated = (u_c != u) | np.any(w != commands.omega_radps, axis=1)
    return ClippedCommands(Commands(u_c, w), saturated)


class FlightModel(ABC):
    """A fleet of N aircraft advanced by the paper's commands.

    Subclasses implement the hooks :meth:`_reset` and :meth:`_advance` (and, when
    they need them, :meth:`_hold` and :meth:`_check_step`); :meth:`reset` and
    :meth:`step` are final. Callers use :meth:`reset` once, then :meth:`step`
    repeatedly.

    Parameters
    ----------
    n_agents : int
        Number of aircraft N.
    envelope : Envelope or None
        When given (``flyable`` policy), the model flies commands clipped to it.
    """

    #: The template methods; a subclass that defines one is refused.
    _FINAL = ("reset", "step")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        overridden = [name for name in FlightModel._FINAL if name in vars(cls)]
        if overridden:
            raise TypeError(
                f"{cls.__qualname__} overrides FlightModel.{overridden[0]}: implement the "
                "hooks (_reset, _hold, _check_step, _advance) instead"
            )

    def __init__(self, n_agents: int, envelope: Envelope | None = None) -> None:
        if envelope is not None and envelope.n_agents != n_agents:
            raise ValueError(f"envelope: expected {n_agents} aircraft, got {envelope.n_agents}")
        self.n_agents = n_agents
        self.envelope = envelope
        self._state: FleetState | None = None
        self.last_saturated: BoolArray = np.zeros(n_agents, dtype=bool)
        self._held: Commands | None = None  # the last Commands object step() accepted
        self._dt_checked = math.nan  # the last step length step() accepted

    @property
    def state(self) -> FleetState:
        """The current fleet state (after the last reset or step)."""
        if self._state is None:
            raise RuntimeError("FlightModel.reset() must be called before use")
        return self._state

    @final
    def reset(self, initial: FleetState) -> FleetState:
        """Place the fleet at ``initial`` and return the state actually reached.

        For the kinematic model this is ``initial`` itself; for JSBSim it is
        the trimmed state read back from the FDMs.
        """
        if initial.n_agents != self.n_agents:
            raise ValueError(f"initial: expected {self.n_agents} aircraft, got {initial.n_agents}")
        self._held = None
        self._dt_checked = math.nan
        self.last_saturated = np.zeros(self.n_agents, dtype=bool)
        state = self._reset(initial.copy())
        self._check_finite(state)
        self._state = state
        return state

    @final
    def step(self, commands: Commands, dt_s: float) -> FleetState:
        """Hold ``commands`` for ``dt_s`` seconds and return the new state.

        Parameters
        ----------
        commands : Commands
            Shape (N,) speeds [m/s] and (N, 3) rates [rad/s]; must be finite.
            Checked once per distinct object (do not change its arrays in place).
        dt_s : float
            Step length [s], > 0 (and whatever the model requires, e.g. whole
            JSBSim periods). Checked once per distinct value.

        Raises
        ------
        ValueError
            If a shape or the step length is wrong.
        FlightModelFailure
            If a command is not finite, the model produces a non-finite state,
            or the model detects a physical failure.
        """
        if self._state is None:
            raise RuntimeError("FlightModel.reset() must be called before use")
        if commands is not self._held:
            self._check_commands(commands)
            self._hold(commands)
            self._held = commands
        if dt_s != self._dt_checked:
            if not (dt_s > 0.0 and math.isfinite(dt_s)):
                raise ValueError(f"dt_s: expected a positive finite step, got {dt_s}")
            self._check_step(dt_s)
            self._dt_checked = dt_s
        new_state = self._advance(commands, dt_s)
        self._check_finite(new_state)
        self._state = new_state
        return new_state

    def _check_commands(self, commands: Commands) -> None:
        """Shapes (N,) and (N, 3), finite values; raises ValueError / FlightModelFailure."""
        check_shape("commands.u_mps", commands.u_mps, (self.n_agents,))
        check_shape("commands.omega_radps", commands.omega_radps, (self.n_agents, 3))
        if not math.isfinite(commands.u_mps.sum() + commands.omega_radps.sum()):
            finite = np.isfinite(commands.u_mps) & np.isfinite(commands.omega_radps).all(axis=1)
            if not finite.all():  # else only the sum overflowed
                bad = int(np.flatnonzero(~finite)[0])
                raise FlightModelFailure(
                    "non_finite", bad, "non-finite command reached the dynamics"
                )

    def set_active(self, active: BoolArray) -> None:
        """Mark which aircraft are still in the encounter, shape (N,).

        The kinematic model freezes inactive aircraft; a 6-DOF aircraft keeps
        flying the commands it is given (it cannot stop).
        """
        state = self.state
        self._state = FleetState(
            state.position_m, state.orientation_rad, state.speed_mps, active.copy()
        )

    @staticmethod
    def _check_finite(state: FleetState) -> None:
        """Raise ``non_finite`` naming the first aircraft with a NaN or infinite state."""
        # A sum is finite iff every term is (an overflow only sends it to the exact test).
        if math.isfinite(
            state.position_m.sum() + state.orientation_rad.sum() + state.speed_mps.sum()
        ):
            return
        finite = (
            np.all(np.isfinite(state.position_m), axis=1)
            & np.all(np.isfinite(state.orientation_rad), axis=1)
            & np.isfinite(state.speed_mps)
        )
        if not np.all(finite):
            bad = int(np.flatnonzero(~finite)[0])
            raise FlightModelFailure("non_finite", bad, "state became NaN or infinite")

    @abstractmethod
    def _reset(self, initial: FleetState) -> FleetState:
        """Hook: initialise internal state from ``initial``; return the state reached."""

    def _hold(self, commands: Commands) -> None:
        """Hook: a new, checked ``Commands`` object will be flown (default: nothing)."""

    def _check_step(self, dt_s: float) -> None:
        """Hook: raise ValueError if the model cannot step by ``dt_s`` (> 0, finite)."""

    @abstractmethod
    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        """Hook: advance by ``dt_s`` with checked commands; return the new state.

        ``commands`` is the object last given to :meth:`_hold`. The model clips it
        to ``self.envelope`` as it sees fit and sets ``self.last_saturated``.
        """

    def diagnostics(self) -> dict[str, FloatArray]:
        """Per-aircraft diagnostics of the last step, unit-named columns of shape (N,).

        Logged as extra ``states.csv`` columns (the JSBSim model reports its
        autopilot references and flown commands); the default has none.
        """
        return {}

    def close(self) -> None:
        """Release resources (FDM instances); the default does nothing."""
