"""Runs of the reproduction: one per (experiment, variant, seed), cached on disk, computed in local
worker processes or on a Dask distributed cluster.

A run's cache file is named by a hash of everything that decides it: world (and a map file's
content), explorer settings, seed, steps, engine (core or ROS graph) and the source of the science
core, so an interrupted reproduction resumes where it stopped and a changed core never serves
stale results. Workers only compute; this process writes the cache, so results from any worker,
local or remote, are kept and reused alike."""

from __future__ import annotations

import functools
import hashlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from eg_ros.core.criteria import CRITERION_TABLE
from eg_ros.core.explorer import Explorer, ExplorerConfig, explore
from eg_ros.core.gridmap import is_map_file
from eg_ros.core.ros_map import read_map_yaml
from eg_ros.core.kernel_cache import code_of, sources_digest
from eg_ros.core.world import GridWorld, noise_spec
from eg_ros.gym_worlds import is_gymnasium
from eg_ros.command_line import option_arguments
from eg_ros.settings import default
from eg_ros.worlds import make_world

ENGINES = ("core", "ros")


#: The code beside the core that decides a run's numbers (relative to the core's folder): the
#: Gymnasium worlds, the world factory, the learning measures; and the libraries of those worlds.
RUN_CODE = ("../gym_worlds.py", "../worlds.py", "../measures/learning.py")
RUN_LIBRARIES = ("gymnasium", "minigrid")


@functools.cache
def core_version() -> str:
    """Hash of what decides a run: the science core's code and built-in maps, RUN_CODE and the
    versions of RUN_LIBRARIES; part of every cache key. Docstrings and comments are left out, so
    documenting the code keeps its cached runs. Once per process: it is the code this process has
    loaded, and parsing the core took half a second a run."""
    return core_version_at(Path(__file__).resolve().parents[1] / "core")


def core_version_at(core: Path) -> str:
    """core_version of the science core in folder ``core`` (another checkout's, say)."""
    from importlib.metadata import PackageNotFoundError, version

    digest = hashlib.sha256(sources_digest(core, code_only=True, data="maps/*.txt").encode())
    for name in RUN_CODE:
        path = core / name
        code = code_of(path.read_text()).encode() if path.exists() else b""
        digest.update(name.encode() + b"\0" + code)
    for library in RUN_LIBRARIES:
        try:
            digest.update(f"{library}=={version(library)}".encode())
        except PackageNotFoundError:
            digest.update(f"{library} absent".encode())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class RunSpec:
    """One exploration run: ``settings`` are ExplorerConfig fields (the seed is ``seed``)."""

    experiment: str
    world: str
    label: str
    settings: dict
    seed: int
    steps: int
    engine: str = "core"
    #: The world's noise instead of its preset's: a preset name or per-action JSON ('' = preset).
    noise: str = ""
    #: A Gymnasium world's make keyword arguments (JSON; '' = none).
    world_options: str = ""
    #: Steps after which the model is held against the world's exact tables (eg_ros.reproduction.
    #: learning); () for none.
    checkpoints: tuple[int, ...] = ()

    def config(self) -> ExplorerConfig:
        return ExplorerConfig(**self.settings, seed=self.seed)

    def key(self, version: str) -> str:
        identity = {
            "world": self.world,
            "config": self.config().to_dict(),
            "steps": self.steps,
            "engine": self.engine,
            "core": version,
        }
        # Each absent unless given, so that earlier keys stay valid.
        if self.noise:
            identity["noise"] = self.noise
        if self.world_options:
            identity["world_options"] = self.world_options
        if self.checkpoints:
            identity["checkpoints"] = list(self.checkpoints)
        if is_map_file(self.world) or Path(self.world).is_file():
            # A map file's content decides the run, not where it lies: the same room written in
            # another checkout is the same run.
            identity["world"] = Path(self.world).name
            identity["map"] = map_digest(self.world)
        return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]


def map_digest(path: str) -> str:
    """A hash of a map file's content: a text map's, or a YAML's and its image's, which decide
    its world."""
    content = Path(path).read_bytes()
    if is_map_file(path):
        content += read_map_yaml(Path(path))["image"].read_bytes()
    return hashlib.sha256(content).hexdigest()[:20]


@dataclass
class RunRecord:
    """What the reports need of a run: visits (S,), action_counts (A,), counts of events, seconds;
    for core runs also the states and actions of every step (steps,) and the chosen candidate's EG
    decomposition (steps,) novelty and progress in nats (NaN without an EG decision), for
    time-resolved measures."""

    spec: RunSpec
    visits: np.ndarray
    action_counts: np.ndarray
    lava_entries: int
    resets: int
    seconds: float
    cached: bool = False
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    novelty: np.ndarray | None = None
    progress: np.ndarray | None = None
    #: The learning measures at each checkpoint: "steps" and one (checkpoints,) array per name of
    #: eg_ros.measures.learning.MEASURES (None: the run had none).
    learning: dict | None = None


def world_of(spec: RunSpec):
    """The world of a run: a grid world preset or map, or a Gymnasium env."""
    if is_gymnasium(spec.world):
        values = {
            "world": spec.world,
            "world_options": spec.world_options,
            "cell_size": default("cell_size"),
            "max_free_cells": default("max_free_cells"),
        }
        return make_world(values, spec.noise, default("lava_reset_after"), spec.seed)
    return GridWorld.from_preset(spec.world, noise=noise_spec(spec.noise), seed=spec.seed)


def _run_learning(spec: RunSpec, world) -> dict:
    """A run stopped at each checkpoint to measure what its model has learnt of the world."""
    from eg_ros.measures import learning

    explorer = Explorer(world, spec.config())
    table = world.transition_matrices()
    reach = learning.reachable(table, world.initial)
    rows = []
    started = time.perf_counter()
    for target in spec.checkpoints:
        while explorer.result.steps < target:
            explorer.step()
        rows.append(learning.checkpoint(
            explorer.model, table, reach, explorer.result.state_action_counts,
            with_empowerment=target in learning.EMPOWERMENT_AT,
        ))
    while explorer.result.steps < spec.steps:
        explorer.step()
    return {
        **_values(explorer.result, time.perf_counter() - started),
        "learning_steps": np.asarray(spec.checkpoints, dtype=np.int64),
        **{name: np.array([row[name] for row in rows]) for name in learning.MEASURES},
    }


def _values(result, seconds: float) -> dict:
    """What a run keeps of its ExplorationResult."""
    return {
        "visits": result.visits,
        "action_counts": result.action_counts,
        "lava_entries": result.lava_entries,
        "resets": result.resets,
        "seconds": seconds,
        "states": np.asarray(result.states, dtype=np.int32),
        "actions": np.asarray(result.actions, dtype=np.int8),
        "novelty": np.asarray(result.novelty, dtype=np.float32),
        "progress": np.asarray(result.progress, dtype=np.float32),
    }


def _run_core(spec: RunSpec) -> dict:
    world = world_of(spec)
    if spec.checkpoints:
        return _run_learning(spec, world)
    started = time.perf_counter()
    result = explore(world, spec.config(), spec.steps)
    return _values(result, time.perf_counter() - started)


def graph_arguments(spec: RunSpec) -> list[str]:
    """The run script's options for ``spec``: every ExplorerConfig field, derived from the
    settings table (none can be left out), the world, its noise and options, and the steps."""
    values = {**spec.config().to_dict(), "world": spec.world, "steps": spec.steps}
    values.update({
        name: value
        for name, value in (("noise", spec.noise), ("world_options", spec.world_options))
        if value
    })
    return option_arguments(values)


def _run_graph(spec: RunSpec) -> dict:
    """The same run through the ROS 2 node graph (scripts/run_experiment.py on a free domain
    id)."""
    if spec.checkpoints:
        raise ValueError(
            f"{spec.experiment}/{spec.label}: a learning run holds the model against the world's"
            " table at its checkpoints in the core; run it with engine 'core'"
        )
    with tempfile.TemporaryDirectory(prefix="eg_ros_reproduce_") as scratch:
        out = Path(scratch) / "run"
        command = [sys.executable, "-P", "-m", "eg_ros.run", *graph_arguments(spec)]
        command += ["--out", str(out), "--quiet"]
        env = dict(os.environ)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        # The package this process runs: `-m` alone would take the one in the working directory
        # first (-P: not), a checkout's source tree, whose numba kernels set-up did not compile.
        package = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [package, env.get("PYTHONPATH")]))
        finished = subprocess.run(command, capture_output=True, text=True, env=env)
        if finished.returncode != 0:
            raise RuntimeError(
                f"graph run {spec.experiment}/{spec.label}/seed {spec.seed} failed "
                f"(exit {finished.returncode}): {finished.stderr.strip()[-2000:]}"
            )
        summary = json.loads((out / "summary.json").read_text())
        return {
            "visits": np.load(out / "visits.npy"),
            "action_counts": np.load(out / "action_counts.npy"),
            "lava_entries": summary["lava_entries"],
            "resets": summary["resets"],
            "seconds": summary["seconds_exploring"],
        }


def compute(spec: RunSpec, version: str) -> dict:
    """The values of run ``spec``, computed here (a worker); RuntimeError if this worker's core is
    not ``version``, whose results would not be the run's."""
    here = core_version()
    if here != version:
        raise RuntimeError(
            f"worker on {os.uname().nodename} runs core {here}, not {version}: install the same"
            " eg_ros on every worker"
        )
    if spec.engine not in ENGINES:
        raise ValueError(f"unknown engine '{spec.engine}'; use one of {', '.join(ENGINES)}")
    return _run_core(spec) if spec.engine == "core" else _run_graph(spec)


def cached_path(spec: RunSpec, cache: Path, version: str) -> Path:
    """Where ``cache`` keeps the run of ``spec`` under core ``version``."""
    return cache / f"{spec.key(version)}.npz"


def store(spec: RunSpec, values: dict, cache: Path, version: str) -> RunRecord:
    """Keep a computed run in ``cache``: the file appears atomically, whole."""
    path = cached_path(spec, cache, version)
    cache.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.partial.npz")
    np.savez(partial, spec=json.dumps(asdict(spec)), **values)
    os.replace(partial, path)
    return load(spec, path, cached=False)


def add_sweep_arguments(
    parser, runs: int, steps: int, quick: str, default_out: str, root: Path
) -> None:
    """The options every sweep script takes: --runs, --steps, --quick (``quick`` says what it
    runs), --dask, --workers, --out (default reports/``default_out``[_quick]) and --cache."""
    parser.add_argument("--runs", type=int, default=None, help=f"seeds (default {runs})")
    parser.add_argument(
        "--steps", type=int, default=None, help=f"steps per run (default {steps})"
    )
    parser.add_argument("--quick", action="store_true", help=quick)
    add_dask_argument(parser)
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="parallel runs (default: cores)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"report folder (default reports/{default_out}[_quick])",
    )
    parser.add_argument(
        "--cache",
        type=Path,
        default=root / "results" / "cache",
        help="run cache shared with reproduce_paper.py (default results/cache)",
    )


def sweep_sizes(
    parser, arguments, runs: tuple[int, int], steps: tuple[int, int]
) -> tuple[int, int]:
    """The seeds and steps of a sweep: --runs and --steps as given, else ``runs`` and ``steps``
    (each (full, quick)) by --quick; argparse's error (exit 2) for a count below 1, --workers
    too."""
    quick = int(bool(arguments.quick))
    chosen = {
        "runs": arguments.runs if arguments.runs is not None else runs[quick],
        "steps": arguments.steps if arguments.steps is not None else steps[quick],
        "workers": arguments.workers,
    }
    for name, value in chosen.items():
        if value < 1:
            parser.error(f"--{name} {value} must be at least 1")
    return chosen["runs"], chosen["steps"]


def sweep_main(name: str, main: Callable[[list[str]], int], argv: list[str]) -> int:
    """A sweep script's exit code: ``main(argv)``'s, or 1 with the reason where a cluster cannot
    be reached or a run cannot be made (finished runs stay cached), 130 on Ctrl-C."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        print(
            f"\n{name}: interrupted; finished runs are cached: run the same command again to"
            " resume",
            file=sys.stderr,
        )
        return 130
    except (RuntimeError, ValueError) as error:
        print(f"{name}: {error}; finished runs are cached", file=sys.stderr)
        return 1


def add_dask_argument(parser) -> None:
    """The ``--dask ADDRESS`` option of the scripts that sweep runs."""
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        default=None,
        help=(
            "run the uncached runs on the Dask cluster whose scheduler is at ADDRESS (e.g."
            " tcp://10.0.0.5:8786) instead of --workers local processes"
        ),
    )


@contextmanager
def executor(workers: int, dask: str | None):
    """Where runs are computed: ``workers`` local processes, or the Dask cluster whose scheduler
    is at ``dask`` (e.g. tcp://10.0.0.5:8786), through its concurrent.futures executor."""
    if dask is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            yield pool
        return
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(dask)
        if scheme == "tcp" and location.rpartition(":")[2].isdigit():
            # A refused port is named at once, not after Client's 10 s of retries.
            socket.create_connection(parse_host_port(location), timeout=10).close()
        client = Client(dask, timeout=10)
    except (OSError, TimeoutError) as error:
        raise RuntimeError(f"--dask {dask}: no Dask scheduler answers there ({error})") from None
    with client, client.get_executor(pure=False) as pool:
        yield pool


def load(spec: RunSpec, path: Path, cached: bool = True) -> RunRecord:
    from eg_ros.measures.learning import MEASURES

    with np.load(path) as data:
        steps = {
            name: data[name]
            for name in ("states", "actions", "novelty", "progress")
            if name in data
        }
        if "learning_steps" in data:
            steps["learning"] = {
                "steps": data["learning_steps"],
                **{name: data[name] for name in MEASURES},
            }
        return RunRecord(
            spec,
            data["visits"],
            data["action_counts"],
            int(data["lava_entries"]),
            int(data["resets"]),
            float(data["seconds"]),
            cached,
            **steps,
        )


def run_all(
    specs: list[RunSpec],
    cache: Path,
    workers: int,
    report: Callable[[RunRecord, int, int], None] | None = None,
    dask: str | None = None,
) -> list[RunRecord]:
    """Every run of ``specs`` (cached ones loaded, the rest on ``workers`` processes or on the
    Dask cluster at ``dask``), in the order given. The longest runs start first, so the workers
    finish together."""
    version = core_version()
    records: dict[int, RunRecord] = {}
    pending = []
    for index, spec in enumerate(specs):
        path = cached_path(spec, cache, version)
        if path.exists():
            records[index] = load(spec, path)
            if report:
                report(records[index], len(records), len(specs))
        else:
            pending.append(index)
    pending.sort(key=lambda i: -expected_cost(specs[i]))
    if pending and workers <= 1 and dask is None:
        for index in pending:
            values = compute(specs[index], version)
            records[index] = store(specs[index], values, cache, version)
            if report:
                report(records[index], len(records), len(specs))
    elif pending:
        with executor(workers, dask) as pool:
            _run_on(pool, specs, pending, cache, version, records, report)
    return [records[i] for i in range(len(specs))]


def _run_on(
    pool: Executor,
    specs: list[RunSpec],
    pending: list[int],
    cache: Path,
    version: str,
    records: dict[int, RunRecord],
    report: Callable[[RunRecord, int, int], None] | None,
) -> None:
    futures = {pool.submit(compute, specs[i], version): i for i in pending}
    try:
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for future in done:
                index = futures.pop(future)
                records[index] = store(specs[index], future.result(), cache, version)
                if report:
                    report(records[index], len(records), len(specs))
    except BaseException:
        for future in futures:
            future.cancel()
        raise


def expected_cost(spec: RunSpec) -> float:
    """A rough relative cost of a run, only to order the queue: EG grows with the number of
    sequences."""
    settings = spec.settings
    if not CRITERION_TABLE[settings.get("criterion", default("criterion"))].builds_channels:
        return spec.steps * 0.1
    candidates = 5 ** settings.get("horizon", 1) if settings.get("objective") == "sequence" else 5
    return spec.steps * candidates * 5 ** settings.get("horizon", 1)
