#!/usr/bin/env python3
"""Soak benchmark: one long run through the ROS 2 graph, printing every node's resident memory at
intervals beside the number of (state, action) pairs visited so far (what the sparse model's
memory grows with).

Starts scripts/run_experiment.py (default: the full 50,000-step EG run), reads each node's pid from
the results folder's nodes.json, and samples VmRSS from /proc every --every seconds. At the end it
prints the RSS of each node after warm-up (the first sample past --warm-up of the steps) against
its last sample, so per-step growth shows as a difference. Memory, not speed: run it on a busy
machine if you like."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def steps_done(out: Path) -> tuple[int, int]:
    """(steps recorded, distinct (state, action) pairs among them) of the model's record."""
    import sqlite3

    try:
        with sqlite3.connect(f"file:{out / 'model_record.sqlite'}?mode=ro", uri=True) as db:
            steps, pairs = db.execute(
                "SELECT COUNT(*), COUNT(DISTINCT state * 5 + action) FROM transitions"
            ).fetchone()
            return int(steps), int(pairs)
    except sqlite3.Error:
        return 0, 0


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--criterion", default="eg")
    parser.add_argument("--horizon", type=int, default=3)
    parser.add_argument(
        "--world",
        default="open_room",
        help="a built-in world or a map file (e.g. a 100 x 100 room)",
    )
    parser.add_argument(
        "--every", type=float, default=30.0, help="seconds between samples (default 30)"
    )
    parser.add_argument(
        "--warm-up", type=float, default=0.1, help="share of the steps counted as warm-up"
    )
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="eg_ros_soak_")) / "run"
    run = subprocess.Popen(
        [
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
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    samples: list[tuple[int, dict[str, float]]] = []
    started = time.monotonic()
    while run.poll() is None:
        time.sleep(args.every)
        if not (out / "nodes.json").exists():
            continue
        pids = {
            name: info["pid"]
            for name, info in json.loads((out / "nodes.json").read_text()).items()
        }
        memory = {name: rss_mib(pid) for name, pid in pids.items()}
        if any(value is None for value in memory.values()):
            continue
        done, pairs = steps_done(out)
        samples.append((done, memory))
        print(
            f"{time.monotonic() - started:7.0f} s  step {done:6d}  pairs {pairs:6d}  "
            + "  ".join(f"{name} {value:6.1f} MiB" for name, value in memory.items()),
            flush=True,
        )
    stdout, stderr = run.communicate()
    if run.returncode != 0:
        print(f"the run failed (exit {run.returncode}): {stderr.strip()[-2000:]}", file=sys.stderr)
        return 1
    print(stdout.strip().splitlines()[-1])
    warm = [s for s in samples if s[0] >= args.warm_up * args.steps]
    if len(warm) >= 2:
        (first_step, first), (last_step, last) = warm[0], warm[-1]
        for name in first:
            growth = (last[name] - first[name]) * 1024 / max(last_step - first_step, 1)
            print(
                f"{name:12s} RSS after warm-up {first[name]:6.1f} MiB at step {first_step}, "
                f"{last[name]:6.1f} MiB at step {last_step}: {growth:+.3f} KiB per step"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
