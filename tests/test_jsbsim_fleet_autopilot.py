"""The ``"python"`` autopilot backend (compiled fleet laws) flies what the readable
:class:`autopilot.Autopilot` flies, on real JSBSim aircraft.

The oracle is the backend as it was before the laws were compiled: one
:class:`autopilot.Autopilot` per aircraft, its airframe built by
:func:`~atm_dnf.dynamics.jsbsim_backends.airframe_of` from each aircraft's
:class:`~atm_dnf.dynamics.jsbsim_fdm.FdmSample`, its commands written through
:meth:`~atm_dnf.dynamics.jsbsim_fdm.JSBSimAircraft.write`, frame by frame across
the fleet. Two identical models, one with each, fly the same 60 s of commands
(beyond every envelope limit) and are compared at every 0.1 s step.

Also: the airframe table of the read-back equals ``airframe_of`` bit for bit, and
the backend runs with ``NUMBA_DISABLE_JIT=1``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from atm_dnf.dynamics.base import FlightModelFailure
from atm_dnf.dynamics.jsbsim_backends import (
    AutopilotAims,
    AutopilotBackend,
    AutopilotSetup,
    CheckFleet,
    PythonAutopilots,
    Readback,
    airframe_of,
)
from atm_dnf.dynamics.jsbsim_fdm import JSBSIM_HZ, JSBSimAircraft, sample_of
from atm_dnf.dynamics.jsbsim_model import JSBSimModel
from atm_dnf.dynamics.jsbsim_readback import (
    airframe_columns,
    fleet_airframes,
    frame_parameters,
)
from atm_dnf.geodesy import FastLocalFrame, LocalFrame
from atm_dnf.profiles import envelope_of_profiles, load_profile
from atm_dnf.state import BoolArray, Commands, FleetState, FloatArray
from autopilot import AirframeState, Autopilot, Targets

#: Largest state difference allowed between the two backends over 60 s [m], [rad],
#: [m/s]: the laws are the same operations in the same order (seen: 0, bit for bit).
RUN_TOL = 1e-9
#: Compiled against interpreted kernels over 5 s [m], [rad], [m/s] (seen: 0).
NO_JIT_TOL = 1e-9
ORIGIN = LocalFrame(37.62, -122.38, 1500.0)


class ObjectAutopilots(AutopilotBackend):
    """The oracle: one :class:`autopilot.Autopilot` per aircraft, frame by frame."""

    name = "python"
    installs_system = False
    position_feedback = True

    def __init__(self, frames_per_update: int, frame: FastLocalFrame, check: CheckFleet) -> None:
        super().__init__(frames_per_update, frame, check)
        self.autopilots: list[Autopilot] = []
        self._aircraft: list[JSBSimAircraft] = []
        self._targets: list[Targets] = []
        self._tick = 0
        self._updated = False

    @property
    def engaged(self) -> bool:
        return bool(self.autopilots)

    def engage(
        self,
        aircraft: Sequence[JSBSimAircraft],
        setups: Sequence[AutopilotSetup],
        airframes: Sequence[AirframeState],
    ) -> None:
        self.autopilots = []
        for setup, airframe in zip(setups, airframes, strict=True):
            ap = Autopilot(setup.gains, setup.limits, setup.trim)
            ap.reset(airframe)
            self.autopilots.append(ap)
        self._aircraft = list(aircraft)
        self._tick = 0
        self._updated = True

    def set_targets(self, targets: FloatArray) -> None:
        self._targets = [Targets(*row) for row in targets.tolist()]

    def fly(self, n_frames: int, values: FloatArray, readback: Readback) -> FloatArray:
        dt_s = self.frames_per_update / JSBSIM_HZ
        for k in range(n_frames):
            if self._tick % self.frames_per_update == 0:
                if k > 0:  # read and check between the frames of a step
                    values = np.array([ac.read() for ac in self._aircraft])
                    self.check_read(values)
                rows = values[:, :14].tolist()
                for ac, ap, target, row in zip(
                    self._aircraft, self.autopilots, self._targets, rows, strict=True
                ):
                    out = ap.update(target, airframe_of(sample_of(row), self.frame), dt_s)
                    ac.write(out.elevator, out.aileron, out.rudder, out.throttle)
                self._updated = True
            for ac in self._aircraft:
                ac.run()
            self._tick += 1
        return np.array([ac.read() for ac in self._aircraft])

    def envelope_saturated(self, readback: FloatArray) -> BoolArray | None:
        if not self._updated:
            return None
        self._updated = False
        return np.array([ap.diagnostics.envelope_saturated for ap in self.autopilots])

    def aims(self) -> AutopilotAims:
        d = [ap.diagnostics for ap in self.autopilots]
        return AutopilotAims(
            *(
                np.array([getattr(x, f) for x in d])
                for f in (
                    "speed_ref_mps",
                    "gamma_ref_rad",
                    "course_ref_rad",
                    "bank_cmd_rad",
                    "cross_track_m",
                    "height_error_m",
                    "envelope_saturated",
                    "control_saturated",
                )
            )
        )

    def close(self) -> None:
        self.autopilots = []


def commands_at(t: float, n: int) -> Commands:
    """Speed steps beyond the envelope, climbs and descents into the limits, turns
    beyond the turn-rate limit and a reversal (aircraft i a little out of phase)."""
    u = np.empty(n)
    omega = np.zeros((n, 3))
    for i in range(n):
        s = t + 3.0 * i
        u[i] = 50.0 if s % 40.0 < 20.0 else 70.0
        omega[i, 1] = 0.08 * math.sin(2.0 * math.pi * s / 25.0)
        omega[i, 2] = 0.15 if s % 30.0 < 12.0 else -0.05
    return Commands(u, omega)


def fly(backend: str | None, position_feedback: bool, duration_s: float = 60.0) -> np.ndarray:
    """Fly 3 c172p for ``duration_s``; every step's (position, angles, speed, aims)."""
    profiles = [load_profile("c172p")] * 3
    model = JSBSimModel(
        profiles,
        ORIGIN,
        envelope_of_profiles(profiles),
        position_feedback=position_feedback,
        autopilot_backend="python",
    )
    if backend == "oracle":
        model.backend = ObjectAutopilots(
            model.backend.frames_per_update, model._fast_frame, model._check_fleet
        )
    start = FleetState(
        np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, -50.0], [2000.0, 0.0, 30.0]]),
        np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3.1], [0.0, 0.0, -3.1]]),
        np.full(3, 50.0),
    )
    model.reset(start)
    rows = []
    for k in range(round(duration_s * 10)):
        state = model.step(commands_at(k / 10.0, 3), 0.1)
        aims = model.backend.aims()
        rows.append(
            np.concatenate(
                [
                    state.position_m.ravel(),
                    state.orientation_rad.ravel(),
                    state.speed_mps,
                    np.concatenate([np.asarray(a, dtype=float) for a in aims]),
                ]
            )
        )
    return np.array(rows)


@pytest.mark.parametrize("position_feedback", [False, True])
def test_compiled_backend_flies_what_the_autopilot_package_flies(position_feedback: bool) -> None:
    oracle = fly("oracle", position_feedback)
    compiled = fly(None, position_feedback)
    assert oracle.shape == compiled.shape == (600, 9 + 9 + 3 + 24)
    assert float(np.abs(compiled - oracle).max()) <= RUN_TOL
    # The run went through the limits: some aims saturated, some not.
    env = compiled[:, 21 + 18 : 21 + 21]
    assert 0.05 < env.mean() < 0.95


def test_airframe_table_equals_airframe_of_bit_for_bit() -> None:
    profiles = [load_profile("c172p")] * 2
    model = JSBSimModel(profiles, ORIGIN, autopilot_backend="python")
    model.reset(
        FleetState(
            np.array([[0.0, 0.0, 0.0], [500.0, -800.0, 20.0]]), np.zeros((2, 3)), np.full(2, 50.0)
        )
    )
    for _ in range(20):
        model.step(Commands(np.full(2, 55.0), np.tile([0.0, 0.03, -0.1], (2, 1))), 0.5)
        values = model._values
        table = np.empty((2, 13))
        fleet_airframes(values, airframe_columns(), frame_parameters(model._fast_frame), table)
        for row, got in zip(values.tolist(), table.tolist(), strict=True):
            want = airframe_of(sample_of(row), model._fast_frame)
            assert got == [getattr(want, f) for f in AirframeState.__dataclass_fields__]


_SHORT_RUN = """
import json, sys
sys.path.insert(0, "tests")
from test_jsbsim_fleet_autopilot import fly
rows = fly(None, True, 5.0)
print(json.dumps(rows.tolist()))
"""


def test_python_backend_runs_with_numba_jit_disabled() -> None:
    root = Path(__file__).resolve().parent.parent
    runs = {}
    for disabled in ("1", "0"):
        done = subprocess.run(
            [sys.executable, "-c", _SHORT_RUN],
            capture_output=True,
            text=True,
            env={**os.environ, "NUMBA_DISABLE_JIT": disabled},
            cwd=root,
            timeout=600,
            check=True,
        )
        runs[disabled] = np.array(json.loads(done.stdout))
    assert runs["1"].shape == runs["0"].shape == (50, 45)
    assert float(np.abs(runs["1"] - runs["0"]).max()) <= NO_JIT_TOL


def test_the_backend_is_the_compiled_one() -> None:
    model = JSBSimModel([load_profile("c172p")], ORIGIN, autopilot_backend="python")
    assert isinstance(model.backend, PythonAutopilots)


def test_every_engine_gets_the_throttle_and_each_aircraft_its_commands() -> None:
    """A mixed fleet (two-engine 737, one-engine c172p): the surface properties hold the
    kernel's last commands of their own aircraft, every engine the throttle."""
    profiles = [load_profile("737"), load_profile("c172p")]
    model = JSBSimModel(profiles, ORIGIN, autopilot_backend="python")
    speeds = np.array([p.envelope.cruise_speed_mps for p in profiles])
    alts = np.array([p.envelope.reference_alt_m for p in profiles]) - ORIGIN.h0_m
    model.reset(
        FleetState(np.column_stack([[0.0, 5000.0], [0.0, 0.0], -alts]), np.zeros((2, 3)), speeds)
    )
    model.step(Commands(speeds + 3.0, np.tile([0.0, 0.01, 0.02], (2, 1))), 1.0)
    assert isinstance(model.backend, PythonAutopilots)
    fleet = model.backend.fleet
    assert fleet is not None
    for i, ac in enumerate(model.aircraft):
        fdm = ac.fdm
        elevator, aileron, rudder, throttle = fleet.commands[i]
        assert fdm["fcs/elevator-cmd-norm"] == elevator
        assert fdm["fcs/aileron-cmd-norm"] == aileron
        assert fdm["fcs/rudder-cmd-norm"] == rudder
        for e in range(ac.n_engines):
            assert fdm[f"fcs/throttle-cmd-norm[{e}]"] == throttle
    assert model.aircraft[0].n_engines == 2


@pytest.mark.parametrize(
    ("gains", "command", "origin_alt_m", "kind", "agent"),
    [
        ({"bank_kp": -3.5, "bank_kd": -0.7}, (50.0, 0.0, 0.05), 1500.0, "loss_of_control", 1),
        ({}, (50.0, -1.0, 0.0), 80.0, "ground_contact", 0),  # both: the first
    ],
)
def test_failures_are_met_where_the_autopilot_package_meets_them(
    gains: dict[str, float],
    command: tuple[float, float, float],
    origin_alt_m: float,
    kind: str,
    agent: int,
) -> None:
    """Steps of 0.5 s (six autopilot updates, five reads between frames): the same
    failure, of the same aircraft, with the same message, after the same steps."""
    failures = []
    for backend in ("oracle", "compiled"):
        c172p = load_profile("c172p")
        broken = dataclasses.replace(c172p, gains=dataclasses.replace(c172p.gains, **gains))
        model = JSBSimModel(
            [c172p, broken], LocalFrame(37.62, -122.38, origin_alt_m), autopilot_backend="python"
        )
        if backend == "oracle":
            model.backend = ObjectAutopilots(
                model.backend.frames_per_update, model._fast_frame, model._check_fleet
            )
        model.reset(
            FleetState(
                np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, 0.0]]), np.zeros((2, 3)), np.full(2, 50.0)
            )
        )
        u, el, az = command
        steps = 0
        with pytest.raises(FlightModelFailure) as info:
            for steps in range(240):  # noqa: B007 (read after the loop)
                model.step(Commands(np.full(2, u), np.tile([0.0, el, az], (2, 1))), 0.5)
        failures.append((info.value.kind, info.value.agent, info.value.detail, steps))
    assert failures[0] == failures[1]
    assert failures[0][0] == kind and failures[0][1] == agent
