"""The same planner on both flight models, and the open-loop replay: behind ``atm-dnf compare``.

:func:`run_comparison` writes three run folders under one directory and the
comparison of :mod:`analysis.tracking`:

- ``DIR/kinematic``: the scenario on the kinematic model (eq. 1), flyable policy;
- ``DIR/jsbsim``: the same scenario on JSBSim, the planner closing the loop on
  the 6-DOF states (tracking error and replanning together);
- ``DIR/jsbsim_open_loop`` (``open_loop=True``): JSBSim flying the command
  history of the kinematic run, tick by tick, with no planner and no capture,
  so its drift from the kinematic path is the autopilot's tracking error alone.

The two models differ only in ``simulation.model``: same planner parameters,
rates, seed, surveillance and policy (JSBSim requires ``flyable``, so the
kinematic run uses it too).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from atm_dnf.dynamics.kinematic import KinematicModel
from atm_dnf.planners.observation import Observation, PlanOutput
from atm_dnf.progress import SimulatedTime
from atm_dnf.run.factory import make_envelope
from atm_dnf.run.folder import write_run_folder
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.scenario.model import Scenario
from atm_dnf.state import Commands, FleetState

KINEMATIC_DIR, JSBSIM_DIR, OPEN_LOOP_DIR = "kinematic", "jsbsim", "jsbsim_open_loop"


class RecordingKinematicModel(KinematicModel):
    """The kinematic model, also recording every command it is given (before clipping).

    Attributes
    ----------
    record : list of (tick, u_mps (N,), omega_radps (N, 3))
        One entry per change of the held command, ``tick`` counted in
        :meth:`step` calls from the reset.
    """

    def __init__(self, n_agents: int, envelope: object = None) -> None:
        super().__init__(n_agents, envelope)  # type: ignore[arg-type]
        self.record: list[tuple[int, np.ndarray, np.ndarray]] = []
        self._tick = 0

    def _reset(self, initial: FleetState) -> FleetState:
        self.record = []
        self._tick = 0
        return super()._reset(initial)

    def _hold(self, commands: Commands) -> None:  # FlightModel.step: once per new command
        self.record.append((self._tick, commands.u_mps.copy(), commands.omega_radps.copy()))

    def _advance(self, commands: Commands, dt_s: float) -> FleetState:
        self._tick += 1
        return super()._advance(commands, dt_s)


class ReplayPlanner:
    """A Planner that returns a recorded command history instead of planning.

    Parameters
    ----------
    record : list of (tick, u_mps, omega_radps)
        From :class:`RecordingKinematicModel`, physics ticks.
    planner_every : int
        Physics ticks per planner tick (the Simulation calls :meth:`plan` on
        ticks 0, planner_every, 2 planner_every, ...).
    """

    def __init__(
        self, record: list[tuple[int, np.ndarray, np.ndarray]], planner_every: int
    ) -> None:
        if not record:
            raise ValueError("ReplayPlanner: the command record is empty")
        self.ticks = np.array([r[0] for r in record])
        self.u = np.stack([r[1] for r in record])
        self.omega = np.stack([r[2] for r in record])
        self.planner_every = planner_every
        self.calls = 0

    @property
    def neighbour_radius_m(self) -> float | None:
        """0: a replay reads no track."""
        return 0.0

    def plan(self, obs: Observation) -> PlanOutput:
        """The command in effect at this planner tick of the recorded run."""
        tick = self.calls * self.planner_every
        self.calls += 1
        k = int(np.searchsorted(self.ticks, tick, side="right")) - 1
        k = max(k, 0)
        n = self.u.shape[1]
        return PlanOutput(
            u_mps=self.u[k].copy(),
            omega_radps=self.omega[k].copy(),
            phi=np.full(n, np.nan),
            lyapunov_terms=np.full(n, np.nan),
            guard_active=np.zeros(n, dtype=bool),
        )


@dataclass(frozen=True)
class ComparisonOutcome:
    """How a comparison ended.

    Attributes
    ----------
    out_dir : Path
    statuses : dict of str to str
        ``"ok"`` / ``"failed"`` per run folder name.
    reasons : dict of str to str
    tracking_csv : Path
    exit_code : int
        0 if every run completed, 3 if any failed while simulating.
    """

    out_dir: Path
    statuses: dict[str, str]
    reasons: dict[str, str]
    tracking_csv: Path
    exit_code: int


def comparison_scenarios(scenario: Scenario) -> tuple[Scenario, Scenario]:
    """(kinematic, jsbsim) versions of a validated JSBSim-ready scenario."""
    jsb = scenario.with_overrides(model="jsbsim", speed_policy="flyable")
    kin = jsb.with_overrides(model="kinematic")
    return kin, jsb


def run_kinematic_recorded(
    scenario: Scenario, on_log: Callable[[float], None] | None = None
) -> tuple[RunResult, RecordingKinematicModel]:
    """Run the kinematic scenario while recording its command history."""
    model = RecordingKinematicModel(scenario.n_agents, make_envelope(scenario))
    return Simulation(scenario, flight_model=model, on_log=on_log).run(), model


def run_open_loop(
    jsbsim_scenario: Scenario,
    record: list[tuple[int, np.ndarray, np.ndarray]],
    duration_s: float,
    on_log: Callable[[float], None] | None = None,
) -> RunResult:
    """JSBSim flying a recorded command history (no planner, no capture)."""
    sim_settings = dataclasses.replace(
        jsbsim_scenario.simulation, duration_s=duration_s, stop_when_all_arrived=False
    )
    scenario = dataclasses.replace(
        jsbsim_scenario,
        name=f"{jsbsim_scenario.name}_open_loop",
        description="open-loop replay of the kinematic run's commands: "
        + jsbsim_scenario.description,
        simulation=sim_settings,
    )
    planner_every = sim_settings.physics_hz // sim_settings.planner_hz
    sim = Simulation(scenario, planner=ReplayPlanner(record, planner_every), on_log=on_log)
    sim.capture = None  # replay exactly: no capture overrides the recorded commands
    return sim.run()


def run_comparison(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    open_loop: bool = False,
    plots: bool = True,
    show_progress: bool = False,
) -> ComparisonOutcome:
    """Run both models (and the open-loop replay), write the folders and ``tracking.csv``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario with an aircraft profile per agent.
    out_dir : path
        Parent folder of the run folders.
    open_loop : bool
        Also replay the kinematic commands into JSBSim.
    plots : bool
        Draw each run's figures and the comparison figures.
    show_progress : bool
        One progress bar per run on stderr (:class:`atm_dnf.progress.SimulatedTime`).

    The folders are written into ``out_dir`` as it is: ownership and atomic
    publication are the caller's (:func:`atm_dnf.outputs.writing`).
    """
    out = Path(out_dir)
    kin_sc, jsb_sc = comparison_scenarios(scenario)
    results: dict[str, RunResult] = {}
    duration_s = scenario.simulation.duration_s
    with SimulatedTime(duration_s, KINEMATIC_DIR, show_progress) as bar:
        kin_result, recorder = run_kinematic_recorded(kin_sc, bar)
    results[KINEMATIC_DIR] = kin_result
    with SimulatedTime(duration_s, JSBSIM_DIR, show_progress) as bar:
        results[JSBSIM_DIR] = Simulation(jsb_sc, on_log=bar).run()
    if open_loop:
        duration = (
            float(kin_result.t_s[-1]) if len(kin_result.t_s) else jsb_sc.simulation.duration_s
        )
        with SimulatedTime(duration, OPEN_LOOP_DIR, show_progress) as bar:
            results[OPEN_LOOP_DIR] = run_open_loop(jsb_sc, recorder.record, duration, bar)
    for name, result in results.items():
        folder = write_run_folder(result, out / name)
        if plots:
            from analysis.plots import plot_run_folder

            plot_run_folder(folder)
    from analysis.tracking import write_comparison

    tracking = write_comparison(out, plots=plots)
    statuses = {k: r.status for k, r in results.items()}
    reasons = {k: r.reason for k, r in results.items()}
    code = 0 if all(s == "ok" for s in statuses.values()) else 3
    return ComparisonOutcome(out, statuses, reasons, tracking, code)
