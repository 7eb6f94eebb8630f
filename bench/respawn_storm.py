#!/usr/bin/env python3
"""Kill every node of a running graph over and over, at random moments: each run SIGKILLs each
of the four nodes --kills-per-node times (by default as often as a run respawns it, three), in a
random order, a random 0.2 to --gap s apart, so that a node may die while another is still being
respawned or catching up.

A sharper search for the respawn hang than bench/fault_loop.py, which kills one node a run at a
fixed step: here every run respawns up to 12 times, with --load cores kept busy. Each run must end
by itself (exit 0, within --timeout), equal the core run of its steps and hold each step exactly
once; a run that does not, or that restarted a node, keeps its output in --keep. Runs use
scripts/run_experiment.py with --stall-timeout 120 and the default --recover-after (30 s): a stuck
graph first restarts the nodes a newcomer cannot reach, then ends with every node's last log lines.
Prints a line per run and a table per criterion."""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402
from cpu_load import busy_cores  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

from eg_ros.run.supervisor import MAX_RESPAWNS, RESPAWNABLE  # noqa: E402

CRITERIA = ("ig", "eg", "pe")
#: What a respawned explorer logs when it takes the gridworld's state from its reader because the
#: executor never delivered it (ExplorerNode.await_first_state).
MISSED_STATE = "never delivered by the executor"
#: What an explorer ends with when no state came (ExplorerNode.await_first_state).
GAVE_UP = "no state from the gridworld on"
#: What Fast DDS's shared-memory transport logs its errors under, in colour.
SHM_ERROR = "RTPS_TRANSPORT_SHM"
COLOUR = r"\x1b\[[0-9;]*m"
#: What the run script says when it restarts a node that a newcomer could not reach
#: (orchestration.restart_unreachable).
RESTARTED = "did not answer a newly joining process"


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead too: its parent, the run script, has not reaped it yet.
    status = Path(f"/proc/{pid}/status")
    return status.exists() and "State:\tZ" not in status.read_text()


def node_pid(out: Path, node: str) -> int | None:
    try:
        return json.loads((out / "nodes.json").read_text())[node]["pid"]
    except (OSError, ValueError, KeyError):
        return None


def one_run(folder: Path, criterion: str, steps: int, gap: float, seed: int,
            timeout: float, kills_per_node: int) -> tuple[bool, int, float, str]:
    """One run under a storm of kills; (passed, kills, seconds, output)."""
    out = folder / "run"
    started = time.monotonic()
    process = subprocess.Popen(
        [
            sys.executable, str(ROOT / "scripts" / "run_experiment.py"),
            "--world", "lava_room", "--steps", str(steps), "--seed", str(seed),
            "--criterion", criterion, "--horizon", "1", "--out", str(out),
            "--compare-core", "--quiet", "--stall-timeout", "120",
        ],
        cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    chooser = random.Random(seed)
    victims = [node for node in RESPAWNABLE for _ in range(kills_per_node)]
    chooser.shuffle(victims)
    kills = 0
    for victim in victims:
        time.sleep(chooser.uniform(0.2, gap))
        # The victim's live process: wait while it is being respawned.
        deadline = time.monotonic() + 60
        while process.poll() is None and time.monotonic() < deadline:
            pid = node_pid(out, victim)
            if pid is not None and alive(pid):
                os.kill(pid, signal.SIGKILL)
                kills += 1
                break
            time.sleep(0.05)
        if process.poll() is not None:
            break
    try:
        output, _ = process.communicate(timeout=max(1.0, timeout - (time.monotonic() - started)))
    except subprocess.TimeoutExpired:
        process.kill()
        output = f"TIMEOUT after {timeout} s\n{process.communicate()[0]}"
        return False, kills, time.monotonic() - started, output
    seconds = time.monotonic() - started
    explorer_log = out / "logs" / "explorer.log"
    if explorer_log.exists():
        output += "".join(
            f"\n[explorer] {line}" for line in explorer_log.read_text().splitlines()
            if MISSED_STATE in line or "waiting for the gridworld's state" in line
        )
    for log in sorted((out / "logs").glob("*.log")):
        output += "".join(
            f"\n[{log.stem}] {re.sub(COLOUR, '', line)}"
            for line in log.read_text(errors="replace").splitlines()
            if SHM_ERROR in line
        )
    if process.returncode != 0:
        return False, kills, seconds, output
    summary = json.loads((out / "summary.json").read_text())
    passed = (
        summary["graph_equals_core"] is True
        and summary["model_transitions"] == summary["recorded_transitions"] == steps
        and sum(summary["respawns"].values()) == kills
        # An explorer that ends itself without the gridworld's state is restarted, and so is a
        # node that a newcomer could not reach.
        and sum(summary["restarts"].values()) == output.count(GAVE_UP) + output.count(RESTARTED)
    )
    return passed, kills, seconds, output + "\n" + json.dumps(summary)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--gap", type=float, default=3.0, help="most seconds between two kills")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds a run may take")
    parser.add_argument("--load", type=int, default=1, help="cores kept busy (default 1)")
    parser.add_argument("--keep", type=Path, default=Path("/tmp/eg_ros_respawn_storm"))
    parser.add_argument(
        "--kills-per-node", type=int, default=MAX_RESPAWNS,
        help=f"SIGKILLs of each node a run (default {MAX_RESPAWNS}, every respawn it has)",
    )
    parser.add_argument(
        "--repeat-seed", type=int, default=None,
        help="every run with this run's seed, criterion and kill schedule (one that failed)",
    )
    arguments = parser.parse_args()
    arguments.keep.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[tuple[bool, int, float]]] = {c: [] for c in CRITERIA}
    with busy_cores(arguments.load):
        for run in range(arguments.runs):
            seed = run if arguments.repeat_seed is None else arguments.repeat_seed
            criterion = CRITERIA[seed % len(CRITERIA)]
            with tempfile.TemporaryDirectory(prefix="eg_ros_storm_") as scratch:
                passed, kills, seconds, output = one_run(
                    Path(scratch), criterion, arguments.steps, arguments.gap, seed,
                    arguments.timeout, arguments.kills_per_node,
                )
            rows[criterion].append((passed, kills, seconds))
            restarted = [
                line.split("'")[1] for line in output.splitlines() if RESTARTED in line
            ]
            # A restart's line says whether a port was replaced; the nodes' shared-memory errors
            # are in the output too.
            if not passed or restarted or SHM_ERROR in output:
                (arguments.keep / f"{run:03d}_{criterion}.log").write_text(output)
            missed, gave_up = output.count(MISSED_STATE), output.count(GAVE_UP)
            note = f"; a state taken from the reader {missed} time(s)" if missed else ""
            note += f"; an explorer ended without a state {gave_up} time(s)" if gave_up else ""
            note += f"; restarted unreachable: {', '.join(restarted)}" if restarted else ""
            shm_errors = output.count(SHM_ERROR)
            note += f"; {shm_errors} shared-memory transport error(s)" if shm_errors else ""
            print(f"[{run + 1}/{arguments.runs}] {criterion} (seed {seed}): {kills} kills, "
                  f"{'ok' if passed else 'FAILED'} in {seconds:.0f} s{note}", flush=True)
    print("\n| criterion | runs | kills | failed | slowest (s) |\n| --- | --- | --- | --- | --- |")
    for criterion, done in rows.items():
        if done:
            print(f"| {criterion} | {len(done)} | {sum(k for _, k, _ in done)} | "
                  f"{sum(not ok for ok, _, _ in done)} | {max(s for _, _, s in done):.0f} |")
    return int(any(not ok for done in rows.values() for ok, _, _ in done))


if __name__ == "__main__":
    raise SystemExit(main())
