#!/usr/bin/env python3
"""How fast each explorer learns a world whose exact tables are known (Gymnasium's toy-text envs,
MiniGrid's navigation envs): EG at T = 1, 2, 3, IG, PE, novelty and the random null.

For every env, explorer and seed: the share of the reachable states and (s, a) pairs visited, the
mean total variation between the true rows and the model's mean over every reachable (s, a), and
the error of the learnt E^2 against the exact one, at checkpoints up to --steps, under the
unbiased update reading and the paper's literal one side by side (every explorer learning as many
try-outs a step). Writes reports/worlds/REPORT.md (the tables at 1,000, 5,000 and 20,000 steps,
each explorer against the random one), measures.json and learning_<update>.png. Runs are cached
with the reproduction's."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

DEFAULT_RUNS, DEFAULT_STEPS = 10, 20_000
QUICK_RUNS, QUICK_STEPS = 2, 1000


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    from eg_ros.reproduction.runner import add_sweep_arguments, sweep_sizes

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_sweep_arguments(
        parser, DEFAULT_RUNS, DEFAULT_STEPS, f"{QUICK_RUNS} seeds x {QUICK_STEPS} steps",
        "worlds", ROOT,
    )
    parser.add_argument("--only", nargs="+", default=None, help="envs (labels) to run")
    parser.add_argument(
        "--updates",
        nargs="+",
        default=None,
        choices=("fresh_try_outs", "try_outs"),
        help="the update readings to run side by side (default: fresh_try_outs try_outs)",
    )
    arguments = parser.parse_args(argv)
    arguments.runs, arguments.steps = sweep_sizes(
        parser, arguments, (DEFAULT_RUNS, QUICK_RUNS), (DEFAULT_STEPS, QUICK_STEPS)
    )
    return arguments


def main(argv: list[str]) -> int:
    arguments = parse_arguments(argv)
    from eg_ros.reproduction import worlds_report
    from eg_ros.reproduction.runner import core_version, run_all

    runs, steps = arguments.runs, arguments.steps
    out = arguments.out or ROOT / "reports" / ("worlds_quick" if arguments.quick else "worlds")
    envs = worlds_report.select(arguments.only)
    updates = tuple(arguments.updates or worlds_report.UPDATES)
    specs = worlds_report.specifications(envs, runs, steps, updates)
    started = time.perf_counter()

    def progress(record, done: int, total: int) -> None:
        if done % 10 == 0 or done == total:
            print(f"[{done}/{total}] {time.perf_counter() - started:.0f} s", flush=True)

    print(f"{len(specs)} runs ({len(envs)} envs, {runs} seeds, {steps} steps) on "
          f"{arguments.workers} worker(s)", flush=True)
    records = run_all(specs, arguments.cache, arguments.workers, progress, arguments.dask)
    setup = {
        "runs": runs,
        "steps": steps,
        "core_version": core_version(),
        "workers": arguments.workers,
        "wall_seconds": time.perf_counter() - started,
        "cpu_seconds": sum(r.seconds for r in records),
    }
    worlds_report.write(out, envs, records, setup, updates)
    print(f"wrote {out / 'REPORT.md'} in {setup['wall_seconds'] / 60:.1f} min")
    return 0


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    sys.path.insert(0, str(ROOT))
    from eg_ros.reproduction.runner import sweep_main

    raise SystemExit(sweep_main("study_worlds", main, sys.argv[1:]))
