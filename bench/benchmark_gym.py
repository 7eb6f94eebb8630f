#!/usr/bin/env python3
"""Benchmark of Gymnasium and MiniGrid worlds: the core's speed on each, and the graph's per-step
overhead on them beside the grid's.

The core (in this process, EG with the defaults but the horizon): steps per second and per-step
median / p99 / max over a run after a warm-up, for each case of CORE_CASES. The graph
(scripts/run_experiment.py --compare-core, EG at T = 1) on each world of GRAPH_WORLDS, in rounds
that take the worlds in turn: the per-step overhead it adds to the core, that is the explorer's
own time per step (its process start-up excluded) less the same run's in this process (its
kernels loaded), and each overhead's ratio to the grid's of the same round. The machine is noisy:
compare the figures of one round, not of different runs."""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    # gymnasium, minigrid and numpy live in the set-up environment (.venv).
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
sys.path[:0] = [str(ROOT.parent), str(ROOT)]

import numpy as np  # noqa: E402

from benchmark_graph import run_one  # noqa: E402
from eg_ros.core import Explorer, ExplorerConfig  # noqa: E402
from eg_ros.settings import SETTINGS  # noqa: E402
from eg_ros.worlds import make_world  # noqa: E402

#: (world, world_options, horizon): the issue's two targets first, then the other kinds.
CORE_CASES = [
    ("gymnasium:FrozenLake-v1", '{"map_name": "8x8", "is_slippery": true}', 3),
    ("gymnasium:Taxi-v4", "", 1),
    ("gymnasium:CliffWalking-v1", "", 2),
    ("gymnasium:MiniGrid-FourRooms-v0", "", 1),
    ("gymnasium:MiniGrid-LavaGapS7-v0", "", 3),
]
GRAPH_WORLDS = [
    ("open_room", ""),
    ("gymnasium:FrozenLake-v1", '{"map_name": "8x8", "is_slippery": true}'),
    ("gymnasium:Taxi-v4", ""),
    ("gymnasium:MiniGrid-LavaGapS7-v0", ""),
]


def core_world(world: str, options: str, seed: int):
    values = {name: setting.default for name, setting in SETTINGS.items()}
    values.update(world=world, world_options=options)
    return make_world(values, "", values["lava_reset_after"], seed)


def core_step_times(world: str, options: str, horizon: int, steps: int, warm_up: int = 0):
    """(steps,) ms of each step of the core after ``warm_up`` steps, and the explorer."""
    explorer = Explorer(core_world(world, options, 0), ExplorerConfig(horizon=horizon, seed=0))
    for _ in range(warm_up):
        explorer.step()
    times = []
    for _ in range(steps):
        started = time.perf_counter()
        explorer.step()
        times.append(time.perf_counter() - started)
    return np.array(times) * 1e3, explorer


def time_core(world: str, options: str, horizon: int, steps: int, warm_up: int) -> str:
    ms, explorer = core_step_times(world, options, horizon, steps, warm_up)
    return (
        f"{world} {options or ''} T={horizon}: {steps / ms.sum() * 1e3:,.0f} steps/s, median"
        f" {np.median(ms):.2f} / p99 {np.percentile(ms, 99):.2f} / max {ms.max():.1f} ms"
        f" ({explorer.world.n_states} states, {explorer.world.n_actions} actions)"
    )


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=3000, help="core steps a case, after warm-up")
    parser.add_argument("--warm-up", type=int, default=100)
    parser.add_argument("--graph-steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=2, help="graph rounds (0: none)")
    args = parser.parse_args()
    print("The core, EG:")
    for world, options, horizon in CORE_CASES:
        print("  " + time_core(world, options, horizon, args.steps, args.warm_up), flush=True)
    graph = argparse.Namespace(criterion="eg", steps=args.graph_steps, seed=0)
    scratch = Path(tempfile.mkdtemp(prefix="eg_ros_bench_gym_"))
    ratios: dict[str, list[float]] = {}
    for round_ in range(args.rounds):
        print(f"The graph beside the core, EG T=1, round {round_ + 1}:", flush=True)
        overheads = {}
        for world, options in GRAPH_WORLDS:
            summary = run_one(graph, world, 1, scratch, options)
            if summary is None:
                return 1
            graph_ms = 1e3 / summary["explorer_steps_per_second"]
            core_ms = core_step_times(world, options, 1, args.graph_steps)[0].mean()
            overheads[world] = graph_ms - core_ms
            print(
                f"  {world}: graph {graph_ms:.2f} ms/step by the explorer's clock, core (warm)"
                f" {core_ms:.2f}, overhead {overheads[world]:.2f} ms/step",
                flush=True,
            )
        for world, overhead in overheads.items():
            ratios.setdefault(world, []).append(overhead / overheads["open_room"])
    for world, values in ratios.items():
        print(
            f"overhead / the grid's: {world}: median {statistics.median(values):.2f}"
            f" ({', '.join(f'{v:.2f}' for v in values)})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
