#!/usr/bin/env python3
"""Benchmark of the core's exploration loop (EG, oracle probes, 10 samples) in the 9 x 9 open room.

For each horizon T it runs, side by side in this process:
  - the fast path and the plain reference (test/reference_impl.py) over the same first steps,
    checking that every decision is identical, and printing the median per-step time of each and
    their ratio;
  - the fast path alone over a longer run, printing steps per second and per-step medians by phase.
The machine is noisy: compare the medians and ratios of one run, not figures of different runs."""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    # numpy, scipy and numba live in the set-up environment (.venv), not in the system Python.
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
sys.path[:0] = [str(ROOT), str(ROOT / "test")]

import numpy as np  # noqa: E402

import reference_impl  # noqa: E402
from eg_ros.core import Explorer, ExplorerConfig, GridWorld  # noqa: E402


def time_fast(
    config: ExplorerConfig, world_name: str, steps: int
) -> tuple[list[float], list[int]]:
    explorer = Explorer(GridWorld.from_preset(world_name, seed=config.seed), config)
    times = []
    for _ in range(steps):
        started = time.perf_counter()
        explorer.step()
        times.append(time.perf_counter() - started)
    return times, explorer.result.actions


def time_reference(
    config: ExplorerConfig, world_name: str, steps: int
) -> tuple[list[float], list[int]]:
    world = GridWorld.from_preset(world_name, seed=config.seed)
    result = reference_impl.explore(
        world,
        config.criterion,
        steps,
        config.horizon,
        seed=config.seed,
        max_iterations=config.max_iterations,
    )
    return result["step_seconds"], result["actions"]


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", default="open_room")
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument(
        "--side-by-side-steps",
        type=int,
        default=60,
        help="steps run by both the fast path and the reference (default 60)",
    )
    parser.add_argument(
        "--steps", type=int, default=5000, help="steps of the fast path alone (default 5000)"
    )
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    for horizon in args.horizons:
        config = ExplorerConfig(criterion="eg", horizon=horizon, seed=args.seed)
        fast_times, fast_actions = time_fast(config, args.world, args.side_by_side_steps)
        reference_times, reference_actions = time_reference(
            config, args.world, args.side_by_side_steps
        )
        same = fast_actions == reference_actions
        fast_median, reference_median = statistics.median(fast_times), statistics.median(
            reference_times
        )
        print(
            f"T={horizon} side by side, first {args.side_by_side_steps} steps: fast median"
            f" {fast_median * 1e3:.2f} ms/step, reference median {reference_median * 1e3:.1f}"
            f" ms/step, ratio {reference_median / fast_median:.0f}x; identical decisions: {same}"
        )
        long_times, _ = time_fast(config, args.world, args.steps)
        total = sum(long_times)
        phases = [(0, 500), (500, 2000), (2000, args.steps)]
        phase_text = ", ".join(
            f"steps {lo}-{hi} median {np.median(long_times[lo:hi]) * 1e3:.2f} ms"
            for lo, hi in phases
            if lo < min(hi, len(long_times))
        )
        print(
            f"T={horizon} fast path, {args.steps} steps: {args.steps / total:.0f} steps/s "
            f"(mean {total / args.steps * 1e3:.2f} ms/step); {phase_text}"
        )
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
