"""Runs of the reproduction: one per (experiment, variant, seed), cached on disk, in worker
processes.

A run's cache file is named by a hash of everything that decides it: world, explorer settings,
seed, steps, engine (core or ROS graph) and the source of the science core, so an interrupted
reproduction resumes where it stopped and a changed core never serves stale results."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from eg_ros.core.explorer import ExplorerConfig, explore
from eg_ros.core.kernel_cache import sources_digest
from eg_ros.core.world import GridWorld

ENGINES = ("core", "ros")


def core_version() -> str:
    """Hash of the science core's code and built-in maps: part of every cache key. Docstrings and
    comments are left out, so documenting the core keeps its cached runs."""
    core = Path(__file__).resolve().parents[1] / "core"
    return sources_digest(core, code_only=True, data="maps/*.txt")[:16]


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
        return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]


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


def _run_core(spec: RunSpec) -> dict:
    world = GridWorld.from_preset(spec.world, seed=spec.seed)
    started = time.perf_counter()
    result = explore(world, spec.config(), spec.steps)
    return {
        "visits": result.visits,
        "action_counts": result.action_counts,
        "lava_entries": result.lava_entries,
        "resets": result.resets,
        "seconds": time.perf_counter() - started,
        "states": np.asarray(result.states, dtype=np.int32),
        "actions": np.asarray(result.actions, dtype=np.int8),
        "novelty": np.asarray(result.novelty, dtype=np.float32),
        "progress": np.asarray(result.progress, dtype=np.float32),
    }


def _run_graph(spec: RunSpec) -> dict:
    """The same run through the ROS 2 node graph (scripts/run_experiment.py on a free domain
    id)."""
    config = spec.config()
    with tempfile.TemporaryDirectory(prefix="eg_ros_reproduce_") as scratch:
        out = Path(scratch) / "run"
        command = [
            sys.executable,
            "-m",
            "eg_ros.orchestration",
            "--world",
            spec.world,
            "--criterion",
            config.criterion,
            "--horizon",
            str(config.horizon),
            "--objective",
            config.objective,
            "--samples",
            str(config.samples),
            "--gain-mode",
            config.gain_mode,
            "--alpha",
            str(config.alpha),
            "--support",
            config.support,
            "--update",
            config.update,
            "--steps",
            str(spec.steps),
            "--seed",
            str(spec.seed),
            "--out",
            str(out),
            "--quiet",
        ]
        env = dict(os.environ)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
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


def execute(spec: RunSpec, cache: Path, version: str) -> RunRecord:
    """Run ``spec`` (or load it from ``cache``); the cache file appears atomically when the run is
    done."""
    path = cache / f"{spec.key(version)}.npz"
    if path.exists():
        return load(spec, path)
    if spec.engine not in ENGINES:
        raise ValueError(f"unknown engine '{spec.engine}'; use one of {', '.join(ENGINES)}")
    values = _run_core(spec) if spec.engine == "core" else _run_graph(spec)
    cache.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.partial.npz")
    np.savez(partial, spec=json.dumps(asdict(spec)), **values)
    os.replace(partial, path)
    return load(spec, path, cached=False)


def load(spec: RunSpec, path: Path, cached: bool = True) -> RunRecord:
    with np.load(path) as data:
        steps = {
            name: data[name]
            for name in ("states", "actions", "novelty", "progress")
            if name in data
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
) -> list[RunRecord]:
    """Every run of ``specs`` (cached ones loaded, the rest on ``workers`` processes), in the order
    given. The longest runs start first, so the workers finish together."""
    version = core_version()
    records: dict[int, RunRecord] = {}
    pending = []
    for index, spec in enumerate(specs):
        path = cache / f"{spec.key(version)}.npz"
        if path.exists():
            records[index] = load(spec, path)
            if report:
                report(records[index], len(records), len(specs))
        else:
            pending.append(index)
    pending.sort(key=lambda i: -expected_cost(specs[i]))
    if pending and workers <= 1:
        for index in pending:
            records[index] = execute(specs[index], cache, version)
            if report:
                report(records[index], len(records), len(specs))
    elif pending:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(execute, specs[i], cache, version): i for i in pending}
            try:
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = futures.pop(future)
                        records[index] = future.result()
                        if report:
                            report(records[index], len(records), len(specs))
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
    return [records[i] for i in range(len(specs))]


def expected_cost(spec: RunSpec) -> float:
    """A rough relative cost of a run, only to order the queue: EG grows with the number of
    sequences."""
    settings = spec.settings
    if settings.get("criterion") != "eg":
        return spec.steps * 0.1
    candidates = 5 ** settings.get("horizon", 1) if settings.get("objective") == "sequence" else 5
    return spec.steps * candidates * 5 ** settings.get("horizon", 1)
