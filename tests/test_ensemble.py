"""Ensembles: per-encounter run folders byte-identical to flying each alone, through the engine.

A mixed study (pairwise encounters of three resolvers and different durations, and
shipped 2-, 3- and 4-agent scenarios set to the same rates with other durations) is
run by the real batch engine three times: every run alone (``ensemble_runs=1``) and in
ensembles on a forked process pool (the engine's choice on Linux), and in ensembles again
on a spawned one; then in ensembles on a real Dask scheduler with two worker processes.
Every file of every run folder must be byte-identical between the four, apart from the
fields of :data:`PER_PROCESS_FIELDS`.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import multiprocessing
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from analysis.reports import folder_metrics
from atm_dnf.batch import RunSpec, Study, load_study, run_batch, run_id
from atm_dnf.batch.engine import (
    ENSEMBLE_MAX_RUNS,
    UNITS_PER_JOB,
    local_start_method,
    make_executor,
    pack,
)
from atm_dnf.batch.job import RECORD, _jsonable, read_record, run_ensemble
from atm_dnf.outputs import MARKER
from atm_dnf.paths import scenarios_dir
from atm_dnf.run.ensemble import EnsembleSimulation, ensemble_key
from atm_dnf.run.folder import package_versions
from atm_dnf.run.summary import pair_distances
from atm_dnf.scenario.loader import load_scenario
from atm_dnf.scenario.model import Scenario

pytestmark = pytest.mark.xdist_group("ensemble_runs")

PAIRWISE = scenarios_dir() / "studies" / "pairwise_random.toml"
PAIRWISE_ENCOUNTERS = 4  # x 3 resolvers
SHIPPED = {  # scenario -> duration [s]: each stops at another tick than its neighbours
    "headon_2agents": 3.0,
    "crossing_90deg": 4.5,
    "vertical_3agents": 2.02,
    "seed_4agents": 5.0,
    "relations_3agents": 2.5,  # another [planner] table: another ensemble key
}
PER_PROCESS_FIELDS = {
    "manifest.json": ("wall_time_s",),
    RECORD: ("wall_time_s",),
    MARKER: ("created_utc", "pid"),
}
"""The only fields allowed to differ between two batches: the wall time of the run, and
when and by which process atm-dnf's marker of the (staging) folder was written."""
AIRLINERS = scenarios_dir() / "studies" / "pairwise_airliners.toml"
GA = scenarios_dir() / "studies" / "pairwise_ga.toml"
AIRLINER_ENCOUNTERS = 6  # x 3 resolvers, 737 pairs
MIXED_AIRFRAME_ENCOUNTERS = (6, 7)  # DNF, the second 737 made an A320: envelopes differ per agent
GA_ENCOUNTERS = 4  # x 3 resolvers, c172p pairs
CONTINUE_ENCOUNTERS = (4, 5)  # DNF, after_capture = "continue", stopped at this duration:
CONTINUE_DURATION_S = 200.0  # every aircraft captured before it, and flying on held
PDIST_SEED = 2026
PDIST_TRIALS = 300  # random fleets of 2-19 aircraft, 1-39 samples, scales 1e-3 to 1e6 m
MIN_METRICS = 30  # a record holds every metric of analysis.metrics.run_metrics


def _shipped(name: str, duration_s: float) -> Scenario:
    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    sim = dataclasses.replace(
        sc.simulation, physics_hz=100, planner_hz=100, log_hz=50, duration_s=duration_s
    )
    return dataclasses.replace(sc, simulation=sim)


def _spec(sc: Scenario, resolver: str) -> RunSpec:
    labels = {"source": sc.name, "kind": "file", "index": 0, "encounter": sc.name}
    labels |= {"model": "kinematic", "seed": 0, "planner.resolver": resolver}
    return RunSpec(run_id(sc), sc, labels)


@pytest.fixture(scope="module")
def mixed_study() -> Study:
    pairwise = load_study(PAIRWISE)
    names = list(dict.fromkeys(r.labels["encounter"] for r in pairwise.runs))
    keep = set(names[:PAIRWISE_ENCOUNTERS])
    runs = [r for r in pairwise.runs if r.labels["encounter"] in keep]
    runs += [_spec(_shipped(n, d), "dnf") for n, d in SHIPPED.items()]
    return Study("mixed", "", PAIRWISE, pairwise.grid_keys, tuple(runs))


def _first_encounters(path: Path, count: int) -> list[RunSpec]:
    """Every run of the first ``count`` encounters of a study."""
    runs = load_study(path).runs
    keep = set(list(dict.fromkeys(r.labels["encounter"] for r in runs))[:count])
    return [r for r in runs if r.labels["encounter"] in keep]


def _variant(spec: RunSpec, name: str, **changes: object) -> RunSpec:
    """The run's scenario renamed and changed (``aircraft_1``: the second agent's profile)."""
    sc = spec.scenario
    agents = list(sc.agents)
    if "aircraft_1" in changes:
        agents[1] = dataclasses.replace(agents[1], aircraft=changes.pop("aircraft_1"))
    sim = dataclasses.replace(sc.simulation, **changes)  # type: ignore[arg-type]
    sc = dataclasses.replace(sc, name=f"{sc.name}_{name}", agents=tuple(agents), simulation=sim)
    return RunSpec(run_id(sc), sc, dict(spec.labels) | {"encounter": sc.name})


@pytest.fixture(scope="module")
def flyable_study() -> Study:
    """Flyable encounters: 737 and c172p pairs x 3 resolvers, 737 / A320 pairs packed with
    the 737 pairs, and c172p pairs that fly on after capture (another ensemble key)."""
    airliners = load_study(AIRLINERS).runs
    ga = load_study(GA).runs
    dnf_airliners = [r for r in airliners if r.labels["planner.resolver"] == "dnf"]
    dnf_ga = [r for r in ga if r.labels["planner.resolver"] == "dnf"]
    runs = _first_encounters(AIRLINERS, AIRLINER_ENCOUNTERS)
    runs += [
        _variant(dnf_airliners[i], "a320", aircraft_1="A320") for i in MIXED_AIRFRAME_ENCOUNTERS
    ]
    runs += _first_encounters(GA, GA_ENCOUNTERS)
    runs += [
        _variant(
            dnf_ga[i],
            "continue",
            after_capture="continue",
            duration_s=CONTINUE_DURATION_S,
            stop_when_all_arrived=False,
        )
        for i in CONTINUE_ENCOUNTERS
    ]
    return Study("flyable", "", GA, ("planner.resolver",), tuple(runs))


@pytest.fixture(scope="module")
def pool() -> Iterator[cf.Executor]:
    """One forked worker (the engine's local pool on Linux; spawned elsewhere)."""
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    context = multiprocessing.get_context(method)
    with cf.ProcessPoolExecutor(1, mp_context=context) as executor:
        yield executor


@pytest.fixture(scope="module")
def spawned_pool() -> Iterator[cf.Executor]:
    """One spawned worker: a fresh interpreter that imports everything itself."""
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as executor:
        yield executor


@pytest.fixture(scope="module")
def batches(
    mixed_study: Study,
    pool: cf.Executor,
    spawned_pool: cf.Executor,
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, Path]:
    """The mixed study flown alone and in ensembles (one forked worker), and in ensembles
    again (one spawned worker)."""
    out = {}
    settings = (
        ("alone", 1, pool),
        ("ensemble", ENSEMBLE_MAX_RUNS, pool),
        ("again", ENSEMBLE_MAX_RUNS, spawned_pool),
    )
    for name, size, executor in settings:
        out[name] = tmp_path_factory.mktemp(name)
        records = run_batch(
            mixed_study, out[name], post=folder_metrics, executor=executor, ensemble_runs=size
        )
        assert [r["status"] for r in records] == ["ok"] * len(mixed_study.runs)
    return out


@pytest.fixture(scope="module")
def flyable_batches(
    flyable_study: Study, pool: cf.Executor, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Path]:
    """The flyable study flown alone and in ensembles (one forked worker)."""
    out = {}
    for name, size in (("alone", 1), ("ensemble", ENSEMBLE_MAX_RUNS)):
        out[name] = tmp_path_factory.mktemp(f"flyable_{name}")
        records = run_batch(
            flyable_study, out[name], post=folder_metrics, executor=pool, ensemble_runs=size
        )
        assert [r["status"] for r in records] == ["ok"] * len(flyable_study.runs)
    return out


def _without(text: str, fields: tuple[str, ...]) -> str:
    """A JSON text with the lines of ``fields`` removed (everything else byte for byte)."""
    for name in fields:
        text, n = re.subn(rf'\n *"{name}": [^\n]*', "", text)
        assert n == 1, f"{name} is expected once"
    return text


def _folder_bytes(folder: Path) -> dict[str, bytes]:
    """Every file of a run folder, the per-process fields taken out."""
    files = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        name = path.relative_to(folder).as_posix()
        data = path.read_bytes()
        if name in PER_PROCESS_FIELDS:
            data = _without(data.decode("utf-8"), PER_PROCESS_FIELDS[name]).encode("utf-8")
        files[name] = data
    return files


def _assert_same_folders(study: Study, a: Path, b: Path) -> None:
    for spec in study.runs:
        left = _folder_bytes(a / "runs" / spec.run_id)
        right = _folder_bytes(b / "runs" / spec.run_id)
        assert sorted(left) == sorted(right), spec.scenario.name
        for name in left:
            assert left[name] == right[name], f"{spec.scenario.name}: {name} differs"


def test_workers_fork_only_from_a_single_threaded_linux_parent() -> None:
    alone = threading.active_count() == 1
    expected = "fork" if sys.platform.startswith("linux") and alone else "spawn"
    assert local_start_method() == expected
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert local_start_method() == "spawn"  # a second thread could hold a lock at the fork
    finally:
        stop.set()
        other.join()


def test_a_forked_pool_starts_its_workers_before_it_is_returned() -> None:
    forks = local_start_method() == "fork"
    with make_executor(2, None) as executor:
        assert isinstance(executor, cf.ProcessPoolExecutor)
        started = len(getattr(executor, "_processes", None) or {})
        assert started == 2 if forks else started <= 2


def test_the_mixed_study_packs_into_ensembles(mixed_study: Study) -> None:
    units = pack(mixed_study.runs, jobs=1)
    sizes = sorted(len(u) for u in units)
    # dnf (4 pairwise + 4 shipped), mvp (4), none (4) pack; relations_3agents flies alone
    assert sum(sizes) == len(mixed_study.runs) == 17
    assert sizes.count(1) >= 1 and max(sizes) > 1
    assert len(units) >= UNITS_PER_JOB
    for unit in units:
        assert len({ensemble_key(s.scenario) for s in unit}) == 1


@pytest.mark.slow
def test_ensemble_folders_are_byte_identical_to_flying_alone(
    mixed_study: Study, batches: dict[str, Path]
) -> None:
    _assert_same_folders(mixed_study, batches["alone"], batches["ensemble"])


@pytest.mark.slow
def test_repeated_ensembles_on_a_spawned_worker_are_byte_identical(
    mixed_study: Study, batches: dict[str, Path]
) -> None:
    _assert_same_folders(mixed_study, batches["ensemble"], batches["again"])


@pytest.mark.slow
def test_metrics_from_memory_equal_the_folder_read_back(
    mixed_study: Study, batches: dict[str, Path]
) -> None:
    for spec in mixed_study.runs:
        folder = batches["ensemble"] / "runs" / spec.run_id
        record = read_record(folder)
        assert record is not None
        # as the record stores them (NaN as null): equal, every metric exactly
        assert record["metrics"] == json.loads(json.dumps(_jsonable(folder_metrics(folder))))
        assert len(record["metrics"]) >= MIN_METRICS


@pytest.mark.slow
def test_dask_ensembles_give_the_same_folders(
    mixed_study: Study, batches: dict[str, Path], tmp_path: Path
) -> None:
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        executor = client.get_executor(pure=False)
        records = run_batch(mixed_study, tmp_path, post=folder_metrics, executor=executor)
    assert [r["status"] for r in records] == ["ok"] * len(mixed_study.runs)
    _assert_same_folders(mixed_study, batches["ensemble"], tmp_path)


def test_the_flyable_study_packs_by_rates_and_capture(flyable_study: Study) -> None:
    units = pack(flyable_study.runs, jobs=1)
    assert sum(len(u) for u in units) == len(flyable_study.runs) == 34
    assert all(len(u) > 1 for u in units)  # every flyable run here flies in an ensemble
    keys = {ensemble_key(s.scenario) for s in flyable_study.runs}
    assert None not in keys
    # 737 (and 737 / A320) x 3 resolvers, c172p x 3 resolvers, c172p flying on
    assert len(keys) == 3 + 3 + 1
    for unit in units:
        assert len({ensemble_key(s.scenario) for s in unit}) == 1


@pytest.mark.slow
def test_flyable_ensemble_folders_are_byte_identical_to_flying_alone(
    flyable_study: Study, flyable_batches: dict[str, Path]
) -> None:
    _assert_same_folders(flyable_study, flyable_batches["alone"], flyable_batches["ensemble"])
    captured_at = []
    for spec in flyable_study.runs:
        events = (flyable_batches["ensemble"] / "runs" / spec.run_id / "events.csv").read_text()
        captured_at.append(sorted(re.findall(r"^([0-9.]+),[^,]*,captured,", events, re.M)))
    # the aircraft of one encounter are captured at different ticks, and encounters stop apart
    assert sum(len(c) == 2 and c[0] != c[1] for c in captured_at) >= len(captured_at) // 2
    assert sum(len(c) < 2 for c in captured_at) >= 1  # someone never captured: flies to the end


def test_a_failing_ensemble_flies_its_runs_alone(tmp_path: Path) -> None:
    good = _shipped("headon_2agents", 0.5)
    broken = dataclasses.replace(
        good, name="broken", planner=dataclasses.replace(good.planner, resolver="bogus")
    )
    specs = [
        _spec(good, "dnf"),
        _spec(broken, "bogus"),
        _spec(_shipped("crossing_90deg", 0.3), "dnf"),
    ]
    with pytest.raises(ValueError, match="ensemble key"):
        EnsembleSimulation([s.scenario for s in specs])
    records = run_ensemble(specs, tmp_path)
    assert [r["status"] for r in records] == ["ok", "failed", "ok"]
    assert "unknown resolver 'bogus'" in records[1]["reason"]
    assert all((tmp_path / "runs" / s.run_id / RECORD).is_file() for s in specs)
    again = run_ensemble(specs, tmp_path)  # published: skipped, not flown again
    assert all(r.get("skipped") for r in again)
    # one ensemble key, a planner that cannot be built: each run fails alone, with its reason
    other = dataclasses.replace(
        broken, simulation=dataclasses.replace(broken.simulation, duration_s=0.4)
    )
    both = [_spec(broken, "bogus"), _spec(other, "bogus")]
    assert ensemble_key(broken) == ensemble_key(other) is not None
    failed = run_ensemble(both, tmp_path / "both")
    assert [r["status"] for r in failed] == ["failed", "failed"]
    assert all("unknown resolver 'bogus'" in r["reason"] for r in failed)


def test_only_compatible_scenarios_have_an_ensemble_key() -> None:
    base = _shipped("headon_2agents", 1.0)
    assert ensemble_key(base) is not None
    sim = base.simulation
    assert (
        ensemble_key(dataclasses.replace(base, simulation=dataclasses.replace(sim, model="jsbsim")))
        is None
    )
    flyable = dataclasses.replace(sim, speed_policy="flyable")
    flyable_key = ensemble_key(dataclasses.replace(base, simulation=flyable))
    assert flyable_key is not None and flyable_key != ensemble_key(base)
    cont = dataclasses.replace(flyable, after_capture="continue")  # the capture rule's scalar
    assert ensemble_key(dataclasses.replace(base, simulation=cont)) not in (flyable_key, None)
    paper_cont = dataclasses.replace(sim, after_capture="continue")  # no capture: no matter
    assert ensemble_key(dataclasses.replace(base, simulation=paper_cont)) == ensemble_key(base)
    mavlink = dataclasses.replace(base.surveillance, kind="mavlink")
    assert ensemble_key(dataclasses.replace(base, surveillance=mavlink)) is None
    sensing = dataclasses.replace(base.planner, sensing_radius_m=0.3)
    assert ensemble_key(dataclasses.replace(base, planner=sensing)) is None
    with pytest.raises(ValueError, match="ensemble"):
        EnsembleSimulation([dataclasses.replace(base, planner=sensing)] * 2)
    faster = dataclasses.replace(sim, physics_hz=200, planner_hz=200)
    assert ensemble_key(dataclasses.replace(base, simulation=faster)) != ensemble_key(base)
    longer = dataclasses.replace(sim, duration_s=9.0)  # durations differ inside an ensemble
    assert ensemble_key(dataclasses.replace(base, simulation=longer)) == ensemble_key(base)


def test_pack_bounds_and_spreads_the_units(mixed_study: Study) -> None:
    pairwise = load_study(PAIRWISE).runs[:120]
    for jobs in (1, 2, 8):
        units = pack(pairwise, jobs)
        assert sorted(r.run_id for u in units for r in u) == sorted(r.run_id for r in pairwise)
        assert max(len(u) for u in units) <= ENSEMBLE_MAX_RUNS
        assert len(units) >= UNITS_PER_JOB * jobs
    assert all(len(u) == 1 for u in pack(pairwise, 1, max_runs=1))


def test_package_versions_are_fresh_dicts_of_one_lookup() -> None:
    first = package_versions()
    first["numpy"] = "changed"
    assert package_versions()["numpy"] != "changed"
    assert package_versions() == package_versions()


def test_pair_distances_are_the_bits_of_pdist_per_sample() -> None:
    rng = np.random.default_rng(PDIST_SEED)
    for _ in range(PDIST_TRIALS):
        t_count, n = int(rng.integers(1, 40)), int(rng.integers(2, 20))
        scale = 10.0 ** rng.uniform(-3.0, 6.0, (t_count, n, 1))
        position = rng.standard_normal((t_count, n, 3)) * scale
        pairs, dist = pair_distances(position)
        assert np.array_equal(pairs, np.stack(np.triu_indices(n, k=1), axis=1))
        reference = np.stack([pdist(position[k]) for k in range(t_count)])
        assert np.array_equal(dist, reference)  # every bit: the writer's CSVs stay as they were


@pytest.mark.slow
def test_the_cli_flies_alone_with_no_ensembles_and_gives_the_same_folders(tmp_path: Path) -> None:
    study = tmp_path / "tiny.toml"
    headon = (scenarios_dir() / "headon_2agents.toml").as_posix()
    crossing = (scenarios_dir() / "crossing_90deg.toml").as_posix()
    study.write_text(
        'schema_version = 1\nname = "tiny"\n'
        f'[[scenarios]]\nfile = "{headon}"\n[[scenarios]]\nfile = "{crossing}"\n'
        '[set]\n"simulation.duration_s" = 1.0\n"simulation.physics_hz" = 100\n'
        '"simulation.planner_hz" = 100\n'
        '[grid]\n"planner.resolver" = ["dnf", "mvp"]\n',
        encoding="utf-8",
    )
    outs = {}
    for name, extra in (("alone", ["--no-ensembles"]), ("ensembles", [])):
        outs[name] = tmp_path / name
        argv = [sys.executable, "-m", "atm_dnf", "batch", str(study), "--out", str(outs[name])]
        done = subprocess.run(
            [*argv, "--no-plots", "--quiet", *extra], capture_output=True, text=True, check=False
        )
        assert done.returncode == 0, done.stderr
    loaded = load_study(study)
    assert sorted(len(u) for u in pack(loaded.runs, 1)) == [2, 2]  # one ensemble per resolver
    _assert_same_folders(loaded, outs["alone"], outs["ensembles"])
