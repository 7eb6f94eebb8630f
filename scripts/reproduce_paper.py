#!/usr/bin/env python3
"""Reproduce "Exploration via Empowerment Gain": every experiment family, N seeds each, a report
with figures.

Runs every explorer of every experiment (eg_ros/reproduction/experiments.py) over --runs seeds of
--steps steps in parallel worker processes on the in-process core (or, with --ros, through the ROS
2 node graph), caches each finished run so an interrupted reproduction resumes, and writes
REPORT.md, measures.json and the figures into --out. Sets itself up on first use
(scripts/bootstrap.py)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

# One BLAS thread per worker: the workers already use every core.
for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

from eg_ros.core.world import GridWorld  # noqa: E402
from eg_ros.settings import SUPPORTS, UPDATES, default  # noqa: E402
from eg_ros.reproduction.experiments import paper_experiments, select  # noqa: E402
from eg_ros.reproduction.report import write_report  # noqa: E402
from eg_ros.reproduction.runner import (  # noqa: E402
    RunSpec,
    add_sweep_arguments,
    core_version,
    run_all,
    sweep_main,
    sweep_sizes,
)

ROOT = Path(__file__).resolve().parents[1]
QUICK_RUNS, QUICK_STEPS = 2, 100
#: The verdicts' seeds start here: apart from every seed a reading was chosen on (the fidelity
#: study's 1-10) or confirmed on (its 101-110), so that no verdict is read off a selection run.
FIRST_SEED = 201


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_sweep_arguments(
        parser, 10, 50_000, f"{QUICK_RUNS} runs of {QUICK_STEPS} steps: checks the pipeline, not"
        " the paper", "paper", ROOT,
    )  # fmt: skip
    parser.add_argument(
        "--first-seed",
        type=int,
        default=FIRST_SEED,
        help=(
            f"the runs' seeds are this and the next --runs - 1 (default {FIRST_SEED}: apart from"
            " the fidelity study's selection seeds 1-10 and confirmation seeds 101-110)"
        ),
    )
    parser.add_argument(
        "--only", nargs="+", metavar="EXPERIMENT", help="run only these experiments"
    )
    parser.add_argument(
        "--world",
        default=None,
        help=(
            "explore this world instead (a built-in world, a text map or a map_server .yaml) with"
            " the explorers of Fig. 1's open room: IG, EG at T = 1, 2, 3 and the extras"
        ),
    )
    parser.add_argument(
        "--support",
        default=default("support"),
        help=f"model support: {', '.join(SUPPORTS)} (default {default('support')})",
    )
    parser.add_argument(
        "--update",
        default=default("update"),
        help=(
            f"what an executed step teaches the model: {', '.join(UPDATES)} (default"
            f" {default('update')})"
        ),
    )
    parser.add_argument(
        "--paper-only",
        action="store_true",
        help="only the paper's explorers: no predictive EG column, no novelty or random baseline",
    )
    parser.add_argument(
        "--ros", action="store_true", help="run every experiment through the ROS 2 node graph"
    )
    arguments = parser.parse_args(argv)
    runs, steps = sweep_sizes(parser, arguments, (10, QUICK_RUNS), (50_000, QUICK_STEPS))
    if arguments.first_seed < 0:
        parser.error(f"--first-seed {arguments.first_seed} must be 0 or more")
    if arguments.support not in SUPPORTS:
        parser.error(
            f"--support '{arguments.support}' is unknown; use one of {', '.join(SUPPORTS)}"
        )
    if arguments.update not in UPDATES:
        parser.error(f"--update '{arguments.update}' is unknown; use one of {', '.join(UPDATES)}")
    try:
        arguments.experiments = select(paper_experiments(), arguments.only)
    except ValueError as error:
        parser.error(str(error))
    if arguments.world is not None:
        if arguments.only and arguments.only != ["open_room"]:
            parser.error("--world takes the open room's explorers; leave out --only")
        try:
            GridWorld.from_preset(arguments.world)
        except ValueError as error:
            parser.error(f"--world: {error}")
        arguments.experiments = [
            dataclasses.replace(
                e, world=arguments.world, notes=f"Fig. 1's explorers on {arguments.world}"
            )
            for e in paper_experiments()
            if e.name == "open_room"
        ]
    if arguments.paper_only:
        arguments.experiments = [
            dataclasses.replace(e, variants=tuple(v for v in e.variants if not v.extra))
            for e in arguments.experiments
        ]
    arguments.runs, arguments.steps = runs, steps
    if arguments.out is None:
        arguments.out = ROOT / "reports" / ("paper_quick" if arguments.quick else "paper")
    return arguments


def specifications(arguments: argparse.Namespace) -> list[RunSpec]:
    engine = "ros" if arguments.ros else "core"
    return [
        RunSpec(
            e.name,
            e.world,
            v.label,
            {**v.settings, "support": arguments.support, "update": arguments.update},
            seed,
            arguments.steps,
            engine,
        )
        for e in arguments.experiments
        for v in e.variants
        for seed in range(arguments.first_seed, arguments.first_seed + arguments.runs)
    ]


def main(argv: list[str]) -> int:
    arguments = parse_arguments(argv)
    specs = specifications(arguments)
    started = time.monotonic()
    print(
        f"{len(specs)} runs ({len(arguments.experiments)} experiments, {arguments.runs} seeds,"
        f" {arguments.steps} steps, {'ROS graph' if arguments.ros else 'core'}) on"
        f" {arguments.workers} worker(s); cache {arguments.cache}",
        flush=True,
    )

    def progress(record, done: int, total: int) -> None:
        elapsed = time.monotonic() - started
        origin = "cached" if record.cached else f"{record.seconds:.1f} s"
        print(
            f"[{done}/{total}] {record.spec.experiment} / {record.spec.label} / seed"
            f" {record.spec.seed}: {origin} (elapsed {elapsed / 60:.1f} min)",
            flush=True,
        )

    records = run_all(specs, arguments.cache, arguments.workers, progress, arguments.dask)
    setup = {
        "runs": arguments.runs,
        "seeds": [arguments.first_seed, arguments.first_seed + arguments.runs - 1],
        "steps": arguments.steps,
        "engine": "ros" if arguments.ros else "core",
        "support": arguments.support,
        "update": arguments.update,
        "core_version": core_version(),
        "quick": arguments.quick,
        "paper_only": arguments.paper_only,
        "workers": arguments.workers,
        "runs_total": len(specs),
        "wall_seconds": time.monotonic() - started,
    }
    claims = write_report(arguments.out, arguments.experiments, records, setup)
    holding = sum(c.verdict == "holds" for c in claims)
    print(
        f"report: {arguments.out / 'REPORT.md'} ({holding} of {len(claims)} claims hold), "
        f"{(time.monotonic() - started) / 60:.1f} min"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(sweep_main("reproduce_paper", main, sys.argv[1:]))
