#!/usr/bin/env python3
"""Benchmark: per-step cost of the ROS 2 graph beside the in-process core, same settings, same run.

Runs scripts/run_experiment.py --compare-core (the graph first, then the core with the same seed)
and prints both per-step times, the overhead the graph adds per step, and whether both made the
same decisions."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--world", default="open_room")
    parser.add_argument("--criterion", default="eg")
    parser.add_argument("--horizon", type=int, default=3)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="eg_ros_bench_")) / "run"
    command = [
        sys.executable,
        str(ROOT / "scripts" / "run_experiment.py"),
        "--world",
        args.world,
        "--criterion",
        args.criterion,
        "--horizon",
        str(args.horizon),
        "--steps",
        str(args.steps),
        "--seed",
        str(args.seed),
        "--out",
        str(out),
        "--compare-core",
        "--quiet",
    ]
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        print(completed.stderr[-3000:], file=sys.stderr)
        return completed.returncode
    summary = json.loads((out / "summary.json").read_text())
    graph_ms = summary["seconds_exploring"] / args.steps * 1e3
    core_ms = summary["core_seconds"] / args.steps * 1e3
    print(
        f"{args.criterion} T={args.horizon} {args.world}, {args.steps} steps: graph {graph_ms:.2f}"
        f" ms/step, core {core_ms:.2f} ms/step, graph overhead {graph_ms - core_ms:.2f} ms/step;"
        f" start-up and collection {summary['seconds_total'] - summary['seconds_exploring']:.1f}"
        f" s; identical decisions: {summary['graph_equals_core']}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
