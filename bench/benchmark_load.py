#!/usr/bin/env python3
"""Service-call latency under CPU load: the graph explores while N cores are kept busy and a
script-side client calls the services the explorer floods; prints percentiles per caller and fails
past the bound.

    python3 bench/benchmark_load.py [--busy 0 1 2] [--steps 20000]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    from cpu_load import CALL_BOUND, stress

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--busy", type=int, nargs="+", default=[0, 1, 2], help="busy cores, one run each"
    )
    parser.add_argument("--steps", type=int, default=20_000)
    arguments = parser.parse_args()
    worst = 0.0
    for busy in arguments.busy:
        with tempfile.TemporaryDirectory() as folder:
            result = stress(Path(folder), busy, arguments.steps)
        lines = result.table().splitlines()
        print("\n".join(lines if busy == arguments.busy[0] else lines[1:]))
        print(
            f"{'':>10} {arguments.steps} steps in {result.seconds:.1f} s; executed"
            f" {result.executed_steps}, model holds {result.model_transitions}; slowest:"
            f" {result.worst()}",
            flush=True,
        )
        worst = max(worst, result.worst()[2])
    print(f"slowest call {worst:.2f} s against the bound of {CALL_BOUND} s")
    raise SystemExit(0 if worst <= CALL_BOUND else 1)
