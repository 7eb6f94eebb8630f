#!/usr/bin/env python3
"""The fault tests over and over under load: each run kills one node of a running graph
(test/test_faults.py, one case per victim; --cases no-respawn for the run a dead model ends) with
--with-load cores kept busy, and a run that fails or hangs keeps its whole output in --keep.
Prints, per case, the runs, the failures, the median and slowest run, and how many node stops
rclpy's teardown held up until the node ended itself (eg_ros.nodes.executor.STOP_GRACE):
unbounded, each of those would have been a run that never ends. A hang that shows once in a
hundred runs shows here."""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESPAWN = "test_a_killed_node_is_respawned_and_the_run_equals_the_core and {case}"
DEFAULT_CASES = ("model-ig", "empowerment-eg", "gridworld-eg", "explorer-pe")
#: Each case's test: the respawn test of one victim, or (no-respawn) the run that a dead model
#: ends, whose run script once died by SIGSEGV in a clean clone.
CASES = {
    **{case: RESPAWN.format(case=case) for case in DEFAULT_CASES},
    "no-respawn": "test_without_respawn_a_dead_node_ends_the_run_naming_it",
}
#: What a node prints when its stop outlasted STOP_GRACE (eg_ros.nodes.executor.end_stuck_stop).
STUCK_STOP = "rclpy's teardown took over"


def stuck_stops(folder: Path) -> list[str]:
    """The node logs under ``folder`` that say their stop was ended by the grace bound."""
    return sorted(
        log.stem for log in folder.rglob("logs/*.log") if STUCK_STOP in log.read_text()
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=100, help="runs in all (default 100)")
    parser.add_argument("--load", type=int, default=1, help="cores kept busy (default 1)")
    parser.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), choices=CASES)
    parser.add_argument("--keep", type=Path, default=Path("/tmp/eg_ros_fault_loop"))
    parser.add_argument("--timeout", type=float, default=420.0, help="seconds a run may take")
    arguments = parser.parse_args()
    arguments.keep.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[tuple[bool, float]]] = {case: [] for case in arguments.cases}
    stuck: dict[str, list[str]] = {case: [] for case in arguments.cases}
    temporary = arguments.keep / "current"
    for run in range(arguments.runs):
        case = arguments.cases[run % len(arguments.cases)]
        command = [
            sys.executable, str(ROOT / "scripts" / "run_tests.py"),
            "test/test_faults.py", "-n", "0", "-x",
            "-k", CASES[case],
            "--with-load", str(arguments.load),
            "--basetemp", str(temporary),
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
        held = stuck_stops(temporary) if temporary.exists() else []
        stuck[case] += held
        if not passed:
            (arguments.keep / f"{run:03d}_{case}.log").write_text(str(output))
        if held or not passed:
            kept = arguments.keep / f"{run:03d}_{case}"
            shutil.copytree(temporary, kept, symlinks=True, dirs_exist_ok=True)
        shutil.rmtree(temporary, ignore_errors=True)
        note = f"; stop held up by the teardown: {', '.join(held)}" if held else ""
        print(f"[{run + 1}/{arguments.runs}] {case}: {'ok' if passed else 'FAILED'}"
              f" in {seconds:.0f} s{note}", flush=True)
    print(
        "\n| case | runs | failed | median (s) | slowest (s) | stops ended by the grace bound |"
        "\n| --- | --- | --- | --- | --- | --- |"
    )
    for case, rows in results.items():
        if not rows:
            continue
        failed = sum(not ok for ok, _ in rows)
        times = [s for _, s in rows]
        print(f"| {case} | {len(rows)} | {failed} | {statistics.median(times):.0f} |"
              f" {max(times):.0f} | {len(stuck[case])} {' '.join(stuck[case])} |")
    return int(any(not ok for rows in results.values() for ok, _ in rows))


if __name__ == "__main__":
    raise SystemExit(main())
