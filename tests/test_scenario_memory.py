"""The run-memory estimate against a real run, and the reading of the machine's memory.

The estimate must not undercount what grows with the log (a run it admits must fit), and
must not overcount it so much that sensible runs are refused. Measured with tracemalloc
(numpy reports its buffers to it) on a real kinematic run and its run-folder frames, at
two durations: the difference cancels the fixed costs.
"""

from __future__ import annotations

import dataclasses
import tracemalloc
from pathlib import Path

import pytest

from atm_dnf.paths import scenarios_dir
from atm_dnf.run.folder import states_frame, summarise_pairs
from atm_dnf.run.simulation import Simulation
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.memory import (
    LOG_BYTES_PER_AGENT_SAMPLE,
    available_memory_bytes,
    estimate_run_bytes,
)
from atm_dnf.scenario.model import Scenario

ESTIMATE_OVER_MEASURED = (1.0, 2.0)
"""Allowed range of (estimated growth) / (measured growth) of a run's memory: never below
the measured growth, at most twice it (measured 1.24 with the compiled planner and the
feed-forward columns)."""


def _scenario(duration_s: float) -> Scenario:
    base = load_scenario(scenarios_dir() / "ring_6agents.toml")
    sim = dataclasses.replace(
        base.simulation, duration_s=duration_s, physics_hz=100, planner_hz=10, log_hz=100
    )
    return dataclasses.replace(base, simulation=sim)


def _measured_peak_bytes(scenario: Scenario) -> int:
    tracemalloc.start()
    try:
        result = Simulation(scenario).run()
        frame = states_frame(result)
        pairs = summarise_pairs(scenario, result.t_s, result.position_m, result.active)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(frame) == len(result.t_s) * scenario.n_agents and len(pairs) == 15
    return peak


def _estimated_bytes(scenario: Scenario) -> int:
    sim = scenario.simulation
    return estimate_run_bytes(
        duration_s=sim.duration_s,
        physics_hz=sim.physics_hz,
        log_hz=sim.log_hz,
        n_agents=scenario.n_agents,
        jsbsim=False,
        broadcast_hz=None,
    ).total_bytes


def test_the_estimate_follows_a_real_run() -> None:
    short, long = _scenario(5.0), _scenario(15.0)
    _measured_peak_bytes(short)  # warm-up: numba loads or compiles the planner kernels once
    measured = _measured_peak_bytes(long) - _measured_peak_bytes(short)
    estimated = _estimated_bytes(long) - _estimated_bytes(short)
    low, high = ESTIMATE_OVER_MEASURED
    assert low <= estimated / measured <= high, (estimated, measured)


def test_the_estimate_counts_every_log_sample() -> None:
    size = estimate_run_bytes(
        duration_s=1e9, physics_hz=1000, log_hz=50, n_agents=2, jsbsim=False, broadcast_hz=None
    )
    assert size.log_samples == 50 * 10**9 + 1
    # the 373 GiB was the first buffer alone (time, one float64 per sample)
    assert 8 * size.log_samples / 2**30 == pytest.approx(372.5, abs=0.1)
    assert size.total_bytes > size.log_samples * 2 * LOG_BYTES_PER_AGENT_SAMPLE


def test_available_memory_is_read_from_meminfo(tmp_path: Path) -> None:
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:  16000000 kB\nMemAvailable:   1234567 kB\n", encoding="ascii")
    assert available_memory_bytes(meminfo) == 1234567 * 1024
    real = available_memory_bytes()
    assert real is not None and real > 0


def test_an_airspace_sized_run_is_not_refused_for_its_pairs() -> None:
    """Beyond 64 aircraft the pair outputs cover the near pairs only, and so does the
    estimate: a 10,000-aircraft, 2 s run at 10 Hz stays far below 2 GiB [bytes]."""
    size = estimate_run_bytes(
        duration_s=2.0, physics_hz=10, log_hz=10, n_agents=10_000, jsbsim=False, broadcast_hz=None
    )
    assert size.total_bytes < 2 * 1024**3
    all_pairs = 10_000 * 9_999 // 2 * 21  # 21 log samples of every pair
    assert size.total_bytes < all_pairs  # the all-pairs count would be 50 million per sample
