"""The FlightModel interface shared by the kinematic and the JSBSim model.

Like scipy's ``OdeSolver``, the public :meth:`FlightModel.step` does the
bookkeeping (shape checks, envelope clipping for the ``flyable`` policy, finite
checks) and subclasses implement only :meth:`FlightModel._advance`. The same
contract test suite (``tests/test_flight_model_contract.py``) runs on every
subclass.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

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

    Subclasses implement :meth:`_reset` and :meth:`_advance`. Callers use
    :meth:`reset` once, then :meth:`step` repeatedly.

    Parameters
    ----------
    n_agents : int
        Number of aircraft N.
    envelope : Envelope or None
        When given (``flyable`` policy), commands are clipped to it before
        the model sees them.
    """

    def __init__(self, n_agents: int, envelope: Envelope | None = None) -> None:
        if envelope is not None and envelope.n_agents != n_agents:
            raise ValueError(f"envelope: expected {n_agents} aircraft, got {envelope.n_agents}")
        self.n_agents = n_agents
        self.envelope = envelope
        self._state: FleetState | None = None
        self.last_saturated: BoolArray = np.zeros(n_agents, dtype=bool)

    @property
    def state(self) -> FleetState:
        """The current fleet state (after the last reset or step)."""
        if self._state is None:
            raise RuntimeError("FlightModel.reset() must be called before use")
        return self._state

    def reset(self, initial: FleetState) -> FleetState:
        """Place the fleet at ``initial`` and return the state actually reached.

        For the kinematic model this is ``initial`` itself; for JSBSim it is
        the trimmed state read back from the FDMs.
        """
        if initial.n_agents != self.n_agents:
            raise ValueError(f"initial: expected {self.n_agents} aircraft, got {initial.n_agents}")
        state = self._reset(initial.copy())
        self._check_finite(state)
        self._state = state
        self.last_saturated = np.zeros(self.n_agents, dtype=bool)
        return state

    def step(self, commands: Commands, dt_s: float) -> FleetState:
        """Hold ``commands`` for ``dt_s`` seconds and return the new state.

        Parameters
        ----------
        commands : Commands
            Shape (N,) speeds [m/s] and (N, 3) rates [rad/s]; must be finite.
        dt_s : float
            Step length [s], > 0.

        Raises
        ------
        FlightModelFailure
            If the model produces a non-finite state, or a subclass detects a
            physical failure.
        """
        check_shape("commands.u_mps", commands.u_mps, (self.n_agents,))
        check_shape("commands.omega_radps", commands.omega_radps, (self.n_agents, 3))
        if not (dt_s > 0.0 and np.isfinite(dt_s)):
            raise ValueError(f"dt_s: expected a positive finite step, got {dt_s}")
        if not (np.all(np.isfinite(commands.u_mps)) and np.all(np.isfinite(commands.omega_radps))):
            bad = int(
                np.flatnonzero(
                    ~np.isfinite(commands.u_mps)
                    | ~np.all(np.isfinite(commands.omega_radps), axis=1)
                )[0]
            )
            raise FlightModelFailure("non_finite", bad, "non-finite command reached the dynamics")
        state = self.state
        if self.envelope is not None:
            clipped = clip_to_envelope(commands, state, self.envelope, dt_s)
            commands = clipped.commands
            self.last_saturated = clipped.saturated
        new_state = self._advance(commands, dt_s)
        self._check_finite(new_state)
        self._state = new_state
        return new_state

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
        """Subclass hook: initialise internal state from ``initial``."""

    @abstractmethod
    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        """Subclass hook: advance by ``dt_s`` with already-checked commands."""

    def diagnostics(self) -> dict[str, FloatArray]:
        """Per-aircraft diagnostics of the last step, unit-named columns of shape (N,).

        Logged as extra ``states.csv`` columns (the JSBSim model reports its
        autopilot references and flown commands); the default has none.
        """
        return {}

    def close(self) -> None:
        """Release resources (FDM instances); the default does nothing."""
