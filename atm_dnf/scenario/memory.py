"""Will a run fit in memory? An estimate of what a run holds, against what the machine has.

A run keeps its whole log in memory until the run folder is written: the
log buffers of :mod:`atm_dnf.run.simulation` (preallocated for every log
sample of the duration), then the ``states.csv`` frame built from them and
the pairwise distances of ``pairs.csv``, and, with MAVLink, every packet of
``traffic.tlog``. All of it grows with the number of log samples
``T = round(duration_s * physics_hz) // (physics_hz // log_hz) + 1``.
:func:`estimate_run_bytes` adds it up (fixed costs such as the imported
libraries are left out); a scenario whose estimate exceeds
:data:`MEMORY_FRACTION` of the memory available when it is checked is
refused (:func:`available_memory_bytes`), so that ``duration_s = 1e9`` is one
problem line instead of a failed 373 GiB allocation.

The per-sample sizes below follow the buffers as the run layer allocates
them; ``tests/test_scenario_memory.py`` measures a real run against the
estimate.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

MEMORY_FRACTION = 0.5
"""A run may plan to use at most this fraction of the memory available.

Half, because the estimate leaves out fixed costs (libraries, JSBSim's
models, Python objects), other processes keep running, and a batch runs
several runs side by side.
"""

F8 = 8  # [bytes] one float64 (or an object pointer)
LOG_BYTES_PER_AGENT_SAMPLE = 15 * F8 + 3
"""Log buffers per aircraft and sample: position (3), orientation (3), speed, u,
omega (3), its feed-forward part (3), phi as float64; active, saturated, guard as bool."""
LOG_BYTES_PER_SAMPLE = 2 * F8
"""Log buffers per sample: time and the Lyapunov function V."""
JSBSIM_BYTES_PER_AGENT_SAMPLE = 9 * F8 + 2
"""JSBSim model diagnostics per aircraft and sample (9 float64 and 2 bool columns)."""
STATES_FRAME_BYTES_PER_ROW = 2 * (21 * F8 + 3)
"""``states.csv`` frame per (sample, aircraft) row: 21 eight-byte columns (with the
geodetic and feed-forward ones) and 3 bool columns, counted twice for the arrays it is
built from."""
ALL_PAIRS_MAX_AGENTS = 64
"""Up to this many aircraft, ``pairs.csv`` and the pair metrics cover every pair; beyond,
only the pairs that came near (``atm_dnf.run.summary``, which reads it from here)."""
NEAR_PAIRS_PER_AGENT = 64
"""Beyond :data:`ALL_PAIRS_MAX_AGENTS`, the pairs per aircraft and sample the estimate
counts: the near pairs are not known before the run (the constant-density benchmark has
about 26 neighbours within its 10-clearance reach), so a generous bound stands in."""
PAIR_BYTES_PER_PAIR_SAMPLE = 3 * F8 + F8 + 1 + F8
"""``pairs.csv`` per pair and sample: the difference vectors, the distances, the
both-active mask and the masked distances."""
TLOG_BYTES_PER_BROADCAST = 2 * (8 + 12 + 38 + 13)
"""``traffic.tlog`` per aircraft and broadcast: two packets (position and
ATTITUDE), each a time stamp, a MAVLink 2 header and checksum, at most 38 bytes
of payload and a signature."""


@dataclass(frozen=True)
class RunSize:
    """What a run is estimated to hold in memory.

    Attributes
    ----------
    log_samples : int
        T, the log samples of the whole duration.
    n_agents : int
    total_bytes : int
        The estimate [bytes].
    """

    log_samples: int
    n_agents: int
    total_bytes: int


def estimate_run_bytes(
    *,
    duration_s: float,
    physics_hz: int,
    log_hz: int,
    n_agents: int,
    jsbsim: bool,
    broadcast_hz: float | None,
    n_intruders: int = 0,
) -> RunSize:
    """Estimate the memory of one run (see the module docstring).

    Parameters
    ----------
    duration_s : float
        Simulated time [s].
    physics_hz, log_hz : int
        Tick and log rates [Hz] (``log_hz`` divides ``physics_hz``).
    n_agents : int
        N aircraft.
    jsbsim : bool
        The JSBSim model (its diagnostics are logged too).
    broadcast_hz : float or None
        MAVLink broadcast rate [Hz], None without MAVLink.
    n_intruders : int
        Spoofing transmitters (each broadcasts like one aircraft).
    """
    ticks = round(duration_s * physics_hz)
    samples = ticks // max(1, physics_hz // log_hz) + 1
    per_agent = LOG_BYTES_PER_AGENT_SAMPLE + STATES_FRAME_BYTES_PER_ROW
    if jsbsim:
        per_agent += 2 * JSBSIM_BYTES_PER_AGENT_SAMPLE
    pairs = n_agents * (n_agents - 1) // 2
    if n_agents > ALL_PAIRS_MAX_AGENTS:
        pairs = min(pairs, n_agents * NEAR_PAIRS_PER_AGENT)
    total = samples * (LOG_BYTES_PER_SAMPLE + n_agents * per_agent)
    total += samples * pairs * PAIR_BYTES_PER_PAIR_SAMPLE
    if broadcast_hz is not None:
        broadcasts = round(duration_s * broadcast_hz) + 1
        total += broadcasts * (n_agents + n_intruders) * TLOG_BYTES_PER_BROADCAST
    return RunSize(samples, n_agents, int(total))


def available_memory_bytes(meminfo: Path = Path("/proc/meminfo")) -> int | None:
    """Memory available to a new process [bytes], or None when the system does not say.

    Linux: ``MemAvailable`` of ``/proc/meminfo`` (free memory plus what the
    kernel can reclaim); elsewhere ``os.sysconf`` free pages times the page size.
    """
    try:
        for line in meminfo.read_text(encoding="ascii").splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES")
        size = os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None
    return int(pages) * int(size) if pages > 0 and size > 0 else None


def gib(n_bytes: float) -> str:
    """``n_bytes`` as GiB text (``"373 GiB"``, ``"0.25 GiB"``)."""
    value = n_bytes / 2**30
    return f"{value:.3g} GiB"
