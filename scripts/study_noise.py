#!/usr/bin/env python3
"""The noise study: Figs. 3 and 4 under K independent try-out batches per candidate and the other
open choices, in open rooms of 7, 9 and 11 cells a side, against the random explorer.

Writes reports/noise/REPORT.md (the tables), rows.json (every measure) and tradeoff.png
(coverage against each preference as K varies). Runs are cached with the reproduction's (content
keys), so the study resumes."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# One BLAS thread per worker: the workers already use every core.
for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

DEFAULT_RUNS, DEFAULT_STEPS = 4, 2000
QUICK_RUNS, QUICK_STEPS = 2, 120
#: The verdict runs at the paper's length: seeds, steps and room sizes.
LONG_RUNS, LONG_STEPS, LONG_SIZES = 10, 50_000, (7, 9)
QUICK_LONG_RUNS, QUICK_LONG_STEPS = 2, 300


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    from eg_ros.reproduction.runner import add_sweep_arguments, sweep_sizes

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_sweep_arguments(
        parser, DEFAULT_RUNS, DEFAULT_STEPS, f"{QUICK_RUNS} seeds x {QUICK_STEPS} steps, 7 x 7",
        "noise", ROOT,
    )  # fmt: skip
    parser.add_argument(
        "--batches",
        type=int,
        nargs="+",
        default=[1, 2, 4, 8],
        help="the values of K studied, smallest first (default 1 2 4 8)",
    )
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=[7, 9, 11], help="room sides (default 7 9 11)"
    )
    parser.add_argument(
        "--long-steps",
        type=int,
        default=None,
        help=f"steps of the verdict runs (default {LONG_STEPS}; 0: none)",
    )
    parser.add_argument(
        "--long-runs", type=int, default=None, help=f"seeds of the verdict runs ({LONG_RUNS})"
    )
    parser.add_argument(
        "--long-cached-only",
        action="store_true",
        help="judge only the verdict runs already in the cache; the report lists the others",
    )
    parser.add_argument(
        "--screen-cached-only",
        action="store_true",
        help="report only the screen's runs already in the cache; the report counts the others",
    )
    arguments = parser.parse_args(argv)
    arguments.runs, arguments.steps = sweep_sizes(
        parser, arguments, (DEFAULT_RUNS, QUICK_RUNS), (DEFAULT_STEPS, QUICK_STEPS)
    )
    if any(k < 1 for k in arguments.batches) or sorted(arguments.batches) != arguments.batches:
        parser.error("--batches takes whole numbers >= 1, smallest first, e.g. 1 2 4 8")
    if any(size < 3 for size in arguments.sizes):
        parser.error("--sizes takes room sides of at least 3 cells")
    return arguments


def cached_and_missing(specs: list, cache: Path) -> tuple[list, list[str]]:
    """The specs of the (world, explorer) pairs whose every seed is in ``cache``, so that no row
    rests on part of its seeds, and a line naming each of the other runs."""
    from eg_ros.reproduction.runner import cached_path, core_version

    version = core_version()
    cached = {id(s): cached_path(s, cache, version).exists() for s in specs}
    complete: dict[tuple[str, str], bool] = {}
    for s in specs:
        pair = (s.experiment, s.label)
        complete[pair] = complete.get(pair, True) and cached[id(s)]
    kept = [s for s in specs if complete[(s.experiment, s.label)]]
    missing = [f"{s.experiment} {s.label} seed {s.seed}" for s in specs if not cached[id(s)]]
    return kept, missing


def main(argv: list[str]) -> int:
    arguments = parse_arguments(argv)
    from eg_ros.reproduction import noise_report, noise_study
    from eg_ros.reproduction.runner import core_version, run_all

    runs, steps = arguments.runs, arguments.steps
    sizes = (7,) if arguments.quick else tuple(arguments.sizes)
    batches = tuple(arguments.batches)
    out = arguments.out or ROOT / "reports" / ("noise_quick" if arguments.quick else "noise")
    specs = noise_study.specifications(runs, steps, batches, sizes)
    screen_missing = []
    if arguments.screen_cached_only:
        specs, screen_missing = cached_and_missing(specs, arguments.cache)
    started = time.perf_counter()

    def progress(record, done: int, total: int) -> None:
        if done % 20 == 0 or done == total:
            print(f"[{done}/{total}] {time.perf_counter() - started:.0f} s", flush=True)

    records = run_all(specs, arguments.cache, arguments.workers, progress, arguments.dask)
    study_worlds = noise_study.worlds(sizes)
    rows = noise_study.evaluate(records, steps, study_worlds)
    long_steps = (
        arguments.long_steps
        if arguments.long_steps is not None
        else (QUICK_LONG_STEPS if arguments.quick else LONG_STEPS)
    )
    long_runs = arguments.long_runs or (QUICK_LONG_RUNS if arguments.quick else LONG_RUNS)
    long_sizes = (7,) if arguments.quick else LONG_SIZES
    long_rows, long_records, missing = [], [], []
    if long_steps:
        print(f"verdict runs: {long_runs} seed(s) x {long_steps} steps", flush=True)
        long_specs = noise_study.long_specifications(long_runs, long_steps, long_sizes)
        if arguments.long_cached_only:
            long_specs, missing = cached_and_missing(long_specs, arguments.cache)
        long_records = run_all(
            long_specs,
            arguments.cache,
            arguments.workers,
            progress,
            arguments.dask,
        )
        long_rows = noise_study.evaluate(
            long_records, long_steps, noise_study.worlds(long_sizes)
        )
    probe = (1,) if arguments.quick else (1, 2, 3, 4)
    probe_steps = QUICK_STEPS if arguments.quick else 1500
    print("the winner's curse, measured", flush=True)
    mechanism = [
        {
            "size": size,
            **noise_study.winners_curse(size, "action_small", probe, probe_steps, 32, 40),
        }
        for size in sizes
    ]
    setup = {
        "runs": runs,
        "steps": steps,
        "sizes": list(sizes),
        "batches": list(batches),
        "core_version": core_version(),
        "wall_seconds": time.perf_counter() - started,
        "cpu_seconds": sum(r.seconds for r in records + long_records),
        "seconds_per_step": noise_study.seconds_per_step(records),
        "screen not run": screen_missing,
        "long": {
            "runs": long_runs,
            "steps": long_steps,
            "sizes": list(long_sizes),
            "not run": missing,
        },
        "mechanism": {"seeds": list(probe), "steps": probe_steps, "draws": 32, "states": 10},
    }
    noise_report.write(out, rows, setup, long_rows, mechanism)
    print(f"wrote {out / 'REPORT.md'}; {setup['wall_seconds'] / 60:.1f} min")
    return 0


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    sys.path.insert(0, str(ROOT))
    from eg_ros.reproduction.runner import sweep_main

    raise SystemExit(sweep_main("study_noise", main, sys.argv[1:]))
