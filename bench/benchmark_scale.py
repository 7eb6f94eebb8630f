#!/usr/bin/env python3
"""Benchmark of the core at scale: EG (the defaults) on open rooms up to 100 x 100 cells.

In one process, side by side: steps per second of the dense model where it fits and of the sparse
model everywhere, at T = 3 (and T = 5 on the largest room), after a warm-up; whether the two make
the same decisions where both run; and first, in a fresh process, its resident memory with the
number of (s, a) the sparse model has observed, every few thousand steps of the largest room. The
machine is noisy: compare the figures of one run. Per-step latency (median, 99th percentile and
max) is bench/benchmark_steps.py's."""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
sys.path.insert(0, str(ROOT))

from eg_ros.core import Explorer, ExplorerConfig  # noqa: E402
from eg_ros.core.gridmap import open_room_text, parse_map  # noqa: E402
from eg_ros.core.world import GridWorld  # noqa: E402


def open_room(side: int) -> GridWorld:
    return GridWorld(parse_map(open_room_text(side), f"open {side} x {side}"), seed=0)


def resident_mib() -> float:
    """The process's resident memory now (VmRSS), MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def timed(side: int, storage: str, horizon: int, warm_up: int, steps: int):
    explorer = Explorer(open_room(side), ExplorerConfig(horizon=horizon, model_storage=storage))
    for _ in range(warm_up):
        explorer.step()
    started = time.perf_counter()
    for _ in range(steps):
        explorer.step()
    return steps / (time.perf_counter() - started), explorer


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000, help="timed steps per configuration")
    parser.add_argument("--warm-up", type=int, default=200, help="steps before timing")
    parser.add_argument("--soak", type=int, default=20_000, help="steps of the memory run")
    parser.add_argument("--t5-steps", type=int, default=300, help="timed steps at T = 5")
    arguments = parser.parse_args()
    print("memory, 100 x 100, sparse, T = 3: steps, observed (s, a), resident MiB")
    before = resident_mib()
    explorer = Explorer(open_room(100), ExplorerConfig(horizon=3, model_storage="sparse"))
    print(f"{0:7d} {0:7d} {resident_mib():8.1f} (before the explorer: {before:.1f})")
    for done in range(1, arguments.soak + 1):
        explorer.step()
        if done % max(1, arguments.soak // 5) == 0:
            rows = explorer.model.observed_rows()
            print(f"{done:7d} {rows:7d} {resident_mib():8.1f}", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    dense = 2 * 5 * explorer.world.n_states**2 * 8 / 1024**3  # counts and means
    print(f"peak resident {peak:.1f} MiB; the dense model's arrays alone: {dense:.1f} GiB")
    del explorer  # the speed runs below start from a clean slate
    print()
    print("room      storage  T  steps/s")
    decisions = {}
    for side, storages in (
        (9, ("dense", "sparse")),
        (40, ("dense", "sparse")),
        (100, ("sparse",)),
    ):
        for storage in storages:
            rate, explorer = timed(side, storage, 3, arguments.warm_up, arguments.steps)
            decisions[side, storage] = explorer.result.actions
            print(f"{side:3d} x {side:<3d} {storage:7s}  3  {rate:7.0f}", flush=True)
    rate, _ = timed(100, "sparse", 5, 20, arguments.t5_steps)
    print(f"100 x 100 sparse   5  {rate:7.1f}", flush=True)
    for side in (9, 40):
        same = decisions[side, "dense"] == decisions[side, "sparse"]
        print(f"{side} x {side}: dense and sparse decisions identical over every step: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
