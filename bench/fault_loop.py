#!/usr/bin/env python3
"""The fault tests over and over under load: each run kills one node of a running graph
(test/test_faults.py, one case per victim) with --with-load cores kept busy, and a run that fails
or hangs keeps its whole output in --keep. Prints, per case, the runs, the failures and the
slowest run: a hang that shows once in a hundred runs shows here."""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = ("model-ig", "empowerment-eg", "gridworld-eg", "explorer-pe")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=100, help="runs in all (default 100)")
    parser.add_argument("--load", type=int, default=1, help="cores kept busy (default 1)")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    parser.add_argument("--keep", type=Path, default=Path("/tmp/eg_ros_fault_loop"))
    parser.add_argument("--timeout", type=float, default=420.0, help="seconds a run may take")
    arguments = parser.parse_args()
    arguments.keep.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[tuple[bool, float]]] = {case: [] for case in arguments.cases}
    for run in range(arguments.runs):
        case = arguments.cases[run % len(arguments.cases)]
        command = [
            sys.executable, str(ROOT / "scripts" / "run_tests.py"),
            "test/test_faults.py", "-n", "0", "-x",
            "-k", f"test_a_killed_node_is_respawned_and_the_run_equals_the_core and {case}",
            "--with-load", str(arguments.load),
        ]
        started = time.monotonic()
        try:
            done = subprocess.run(
                command, cwd=ROOT, capture_output=True, text=True, timeout=arguments.timeout
            )
            passed, output = done.returncode == 0, done.stdout + done.stderr
        except subprocess.TimeoutExpired as expired:
            passed = False
            output = f"TIMEOUT after {arguments.timeout} s\n{expired.stdout or ''}"
        seconds = time.monotonic() - started
        results[case].append((passed, seconds))
        if not passed:
            (arguments.keep / f"{run:03d}_{case}.log").write_text(str(output))
        print(f"[{run + 1}/{arguments.runs}] {case}: {'ok' if passed else 'FAILED'}"
              f" in {seconds:.0f} s", flush=True)
    print("\n| case | runs | failed | slowest (s) |\n| --- | --- | --- | --- |")
    for case, rows in results.items():
        failed = sum(not ok for ok, _ in rows)
        print(f"| {case} | {len(rows)} | {failed} | {max(s for _, s in rows):.0f} |")
    return int(any(not ok for rows in results.values() for ok, _ in rows))


if __name__ == "__main__":
    raise SystemExit(main())
