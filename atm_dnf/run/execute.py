"""One run from scenario to run folder: build, run, write (and optionally plot).

The batch runner and the CLI both go through :func:`execute_run`. A run that
fails while simulating is an outcome, not an exception: its folder is
written with what was logged and the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from atm_dnf.run.folder import write_run_folder
from atm_dnf.run.simulation import RunResult, Simulation
from atm_dnf.scenario.model import Scenario
from atm_dnf.transport.ground_station import MavlinkOut, live_surveillance

EXIT_OK = 0
EXIT_RUN_FAILED = 3


@dataclass(frozen=True)
class RunOutcome:
    """How one run ended.

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"failed"``.
    reason : str
        Why it failed (empty when ok).
    exit_code : int
        0 or 3, as the CLI returns it.
    out_dir : Path
        The run folder.
    wall_time_s : float
    """

    status: str
    reason: str
    exit_code: int
    out_dir: Path
    wall_time_s: float = 0.0


def simulate(
    scenario: Scenario,
    on_log: Callable[[float], None] | None = None,
    mavlink_out: MavlinkOut | None = None,
) -> RunResult:
    """Fly ``scenario`` in this process, or one process per aircraft for MAVLink over UDP.

    ``on_log(t_s)`` is called as simulated time advances (progress bars);
    ``mavlink_out`` also streams the MAVLink traffic live to a ground station.
    """
    surv = scenario.surveillance
    if surv.kind == "mavlink" and surv.transport == "udp":  # one OS process per aircraft
        from atm_dnf.transport.coordinator import run_udp

        hz = scenario.simulation.physics_hz
        sync = None if on_log is None else (lambda tick, _pids: on_log(tick / hz))
        return run_udp(scenario, on_sync=sync, mavlink_out=mavlink_out)
    live = None if mavlink_out is None else live_surveillance(scenario, mavlink_out)
    return Simulation(scenario, surveillance=live, on_log=on_log).run()


def execute_run(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    plots: bool = True,
    on_log: Callable[[float], None] | None = None,
    mavlink_out: MavlinkOut | None = None,
) -> RunOutcome:
    """Simulate ``scenario`` and write its run folder to ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    out_dir : path
        Folder to write (created if needed).
    plots : bool
        Also draw the figures into ``out_dir/plots`` (the analysis package
        is imported only then).
    on_log : callable(t_s), optional
        Progress callback (:class:`atm_dnf.progress.SimulatedTime`).
    mavlink_out : MavlinkOut or None
        Also stream the MAVLink traffic live to a ground station.

    The folder is written as it is: ownership and atomic publication are the
    caller's (the CLI goes through :func:`atm_dnf.outputs.writing`).
    """
    result = simulate(scenario, on_log, mavlink_out)
    folder = write_run_folder(result, out_dir)
    if plots:
        from analysis.plots import plot_run_folder

        plot_run_folder(folder)
    code = EXIT_OK if result.status == "ok" else EXIT_RUN_FAILED
    return RunOutcome(result.status, result.reason, code, folder, result.wall_time_s)
