#!/usr/bin/env python3
"""Benchmark: per-step cost of the ROS 2 graph beside the in-process core, same settings, same run.

Runs scripts/run_experiment.py --compare-core (the graph first, then the core with the same seed)
for each world and horizon in turn and prints both per-step times, the overhead the graph adds per
step, the graph's step latency (median, 99th percentile and largest, as the explorer measured
it) and whether both made the same decisions. ``open:N`` is an N x N open room (a text map
written for the run): the default compares the 9 x 9 room with a 100 x 100 one."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    # numpy (behind eg_ros.core) lives in the set-up environment (.venv), not in the system Python.
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
sys.path.insert(0, str(ROOT))

from eg_ros.core.gridmap import open_room_text  # noqa: E402


def open_room_file(side: int, folder: Path) -> Path:
    """An N x N open room as a text map file in ``folder``."""
    path = folder / f"open_{side}.txt"
    path.write_text(open_room_text(side))
    return path


def run_one(
    args: argparse.Namespace, world: str, horizon: int, scratch: Path, options: str = ""
) -> dict | None:
    """One --compare-core run, printed; its summary (None if it failed)."""
    if world.startswith("open:"):
        world = str(open_room_file(int(world.split(":")[1]), scratch))
    out = scratch / f"run_{len(list(scratch.glob('run_*')))}"
    command = [
        sys.executable,
        str(ROOT / "scripts" / "run_experiment.py"),
        "--world",
        world,
        "--criterion",
        args.criterion,
        "--horizon",
        str(horizon),
        "--steps",
        str(args.steps),
        "--seed",
        str(args.seed),
        "--out",
        str(out),
        "--compare-core",
        "--quiet",
        *(["--world-options", options] if options else []),
    ]
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        print(completed.stderr[-3000:], file=sys.stderr)
        return None
    summary = json.loads((out / "summary.json").read_text())
    graph_ms = summary["seconds_exploring"] / args.steps * 1e3
    core_ms = summary["core_seconds"] / args.steps * 1e3
    latency = summary["step_ms"]
    print(
        f"{args.criterion} T={horizon} {world}, {args.steps} steps: graph {graph_ms:.2f}"
        f" ms/step (step p50 {latency['p50']:.2f}, p99 {latency['p99']:.2f}, max"
        f" {latency['max']:.1f} ms), core {core_ms:.2f} ms/step, graph overhead"
        f" {graph_ms - core_ms:.2f} ms/step; the explorer's own rate"
        f" {summary['explorer_steps_per_second']:.0f} steps/s; identical decisions:"
        f" {summary['graph_equals_core']}"
    )
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", nargs="+", default=["open_room", "open:100"])
    parser.add_argument("--criterion", default="eg")
    parser.add_argument("--horizon", type=int, nargs="+", default=[3])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="eg_ros_bench_"))
    for world in args.world:
        for horizon in args.horizon:
            if run_one(args, world, horizon, scratch) is None:
                return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
