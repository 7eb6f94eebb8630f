#!/usr/bin/env python3
"""The fidelity study: every claim of the paper under each reading of the choices it leaves open.

Runs the paper's experiment families (paper explorers), open rooms of 7, 9, 11 and 15 cells a side
at T = 1, 2, 3 and a 15 x 15 lava room under every reading, on the reproduction's cached runner,
then writes reports/fidelity/REPORT.md with the claims x readings table, the time-resolved
verdicts, the frontier mechanism (the EG decomposition of eqs. 10-12) and figures. Cached runs make
it resumable."""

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

DEFAULT_RUNS, DEFAULT_STEPS = 10, 2000
QUICK_RUNS, QUICK_STEPS = 2, 150
#: The coverage target's run length (the paper's 50,000 steps) and its seeds, for the best reading
#: only.
LONG_RUNS, LONG_STEPS = 3, 50_000
QUICK_LONG_RUNS, QUICK_LONG_STEPS = 1, 300


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    from eg_ros.reproduction.runner import add_sweep_arguments, sweep_sizes

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_sweep_arguments(
        parser, DEFAULT_RUNS, DEFAULT_STEPS,
        f"{QUICK_RUNS} seeds x {QUICK_STEPS} steps: checks the pipeline in a few minutes",
        "fidelity", ROOT,
    )  # fmt: skip
    parser.add_argument(
        "--no-confirm",
        dest="confirm",
        action="store_false",
        help=(
            "skip the confirmation of the best reading on seeds and room sizes the study did not"
            " see"
        ),
    )
    parser.add_argument(
        "--readings",
        nargs="+",
        default=None,
        help=(
            "readings to study (default: all of eg_ros.reproduction.fidelity.READINGS; "
            "EXTRA_READINGS may be named too)"
        ),
    )
    parser.add_argument(
        "--long-steps",
        type=int,
        default=None,
        help=(
            f"steps of the coverage-target runs of the best reading (default {LONG_STEPS}; 0:"
            " none)"
        ),
    )
    parser.add_argument(
        "--long-runs",
        type=int,
        default=None,
        help=f"seeds of the coverage-target runs (default {LONG_RUNS})",
    )
    arguments = parser.parse_args(argv)
    arguments.runs, arguments.steps = sweep_sizes(
        parser, arguments, (DEFAULT_RUNS, QUICK_RUNS), (DEFAULT_STEPS, QUICK_STEPS)
    )
    return arguments


def main(argv: list[str]) -> int:
    arguments = parse_arguments(argv)
    from eg_ros.reproduction import fidelity, fidelity_report
    from eg_ros.reproduction.runner import core_version, run_all

    known = {**fidelity.READINGS, **fidelity.EXTRA_READINGS}
    names = arguments.readings or list(fidelity.READINGS)
    unknown = [n for n in names if n not in known]
    if unknown:
        print(
            f"study_fidelity: unknown reading(s) {', '.join(map(repr, unknown))}; readings are "
            f"{', '.join(map(repr, known))}",
            file=sys.stderr,
        )
        return 2
    readings = {n: known[n] for n in names}
    runs, steps = arguments.runs, arguments.steps
    out = arguments.out or ROOT / "reports" / ("fidelity_quick" if arguments.quick else "fidelity")
    specs = fidelity.specifications(readings, runs, steps)
    started = time.perf_counter()

    def progress(record, done: int, total: int) -> None:
        if done % 20 == 0 or done == total:
            print(f"[{done}/{total}] {time.perf_counter() - started:.0f} s", flush=True)

    records = run_all(specs, arguments.cache, arguments.workers, progress, arguments.dask)
    results = fidelity.evaluate(list(readings), records, steps)
    best = max(results, key=fidelity.robust_count).reading
    # The choice held against what it was not chosen on: other seeds, other room sizes.
    confirmation = None
    if arguments.confirm:
        seeds = range(fidelity.CONFIRM_SEEDS.start, fidelity.CONFIRM_SEEDS.start + runs)
        print(f"confirmation: seeds {seeds.start}-{seeds.stop - 1}, rooms "
              f"{fidelity.CONFIRM_SIZES}", flush=True)
        unseen = run_all(
            fidelity.specifications(readings, runs, steps, seeds=seeds,
                                    sizes=fidelity.CONFIRM_SIZES),
            arguments.cache,
            arguments.workers,
            progress,
            arguments.dask,
        )
        confirmation = {
            "seeds": [seeds.start, seeds.stop - 1],
            "sizes": list(fidelity.CONFIRM_SIZES),
            "results": fidelity.evaluate(list(readings), unseen, steps, fidelity.CONFIRM_SIZES),
            "cpu_seconds": sum(r.seconds for r in unseen),
        }
    long_steps = (
        arguments.long_steps
        if arguments.long_steps is not None
        else (QUICK_LONG_STEPS if arguments.quick else LONG_STEPS)
    )
    long_runs = arguments.long_runs or (QUICK_LONG_RUNS if arguments.quick else LONG_RUNS)
    long_rows = []
    if long_steps:
        print(f"coverage target: {best}, {long_runs} seed(s) x {long_steps} steps", flush=True)
        long_records = run_all(
            fidelity.long_specifications(best, readings[best], long_runs, long_steps),
            arguments.cache,
            arguments.workers,
            progress,
            arguments.dask,
        )
        points = tuple(p for p in (1000, 2000, 5000, 10_000, 20_000, 50_000) if p < long_steps) + (
            long_steps,
        )
        long_rows = fidelity.long_coverage(long_records, points)
        records_cpu = sum(r.seconds for r in long_records)
    else:
        points, records_cpu = (), 0.0
    probe_steps, probe_seeds = min(steps, 1000), range(1, min(runs, 3) + 1)
    rows = []
    for name in readings:
        for horizon in (1, 3):
            rows += fidelity.candidate_decomposition(
                name, readings[name], "open_room_11", horizon, probe_seeds, probe_steps
            )
        rows += fidelity.candidate_decomposition(
            name,
            readings[name],
            "action_noise_small",
            1,
            probe_seeds,
            probe_steps,
            fidelity.by_reliability,
            after=probe_steps // 2,
        )
    setup = {
        "runs": runs,
        "steps": steps,
        "quick": arguments.quick,
        "readings": readings,
        "core_version": core_version(),
        "workers": arguments.workers,
        "wall_seconds": time.perf_counter() - started,
        "cpu_seconds": sum(r.seconds for r in records) + records_cpu,
        "long": {
            "reading": best,
            "runs": long_runs,
            "steps": long_steps,
            "points": list(points),
            "rows": long_rows,
        },
    }
    mechanism = {
        "setup": (
            f"seeds {probe_seeds.start}-{probe_seeds.stop - 1}, {probe_steps} steps; in the "
            f"noise room from step {probe_steps // 2} on"
        ),
        "rows": rows,
    }
    fidelity_report.write(out, results, records, setup, mechanism, confirmation)
    print(
        f"wrote {out / 'REPORT.md'}; best reading: {best}; {setup['wall_seconds'] / 60:.1f} min,"
        f" {setup['cpu_seconds'] / 60:.1f} CPU-min of exploring"
    )
    return 0


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    sys.path.insert(0, str(ROOT))
    from eg_ros.reproduction.runner import sweep_main

    raise SystemExit(sweep_main("study_fidelity", main, sys.argv[1:]))
