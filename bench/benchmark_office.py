#!/usr/bin/env python3
"""End-to-end benchmark on a real-sized map_server map: an office floor of 30 m x 15 m at 0.05 m
per pixel (bench/office_map.py), explored through the ROS 2 graph with the default EG at cell_size
0.5, by scripts/run_experiment.py as a user runs it.

Prints the wall time of the whole command (start-up, exploring, results), the exploring rate, the
map's cells and the heat map drawn over the map image (visitation.png in the results folder)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from office_map import write_office_map  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--out", type=Path, default=None, help="results folder (default: temp)")
    arguments = parser.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="eg_ros_office_"))
    world = write_office_map(scratch / "map")
    out = arguments.out or scratch / "run"
    command = [
        sys.executable,
        str(ROOT / "scripts" / "run_experiment.py"),
        "--world",
        str(world),
        "--cell-size",
        "0.5",
        "--steps",
        str(arguments.steps),
        "--out",
        str(out),
        "--quiet",
    ]
    started = time.monotonic()
    finished = subprocess.run(command, capture_output=True, text=True)
    wall = time.monotonic() - started
    if finished.returncode != 0:
        print(f"the run failed (exit {finished.returncode}): {finished.stderr[-2000:]}")
        return 1
    summary = json.loads((out / "summary.json").read_text())
    print(
        f"office floor {world}: {summary['n_states']} cells of 0.5 m;"
        f" {summary['steps']} steps end to end in {wall / 60:.2f} min"
        f" ({summary['steps_per_second']:.0f} steps/s exploring);"
        f" {summary['states_visited']} cells visited; heat map {out / 'visitation.png'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
