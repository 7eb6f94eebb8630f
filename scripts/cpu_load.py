"""The graph under CPU contention: busy cores, and the latency of every service call made while
they spin.

Used by test/test_load.py (a short run in the suite), bench/benchmark_load.py (the long form) and
``scripts/run_tests.py --with-load N``."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

#: Seconds: the longest a service call may take under load. A healthy round trip takes
#: milliseconds; a lost answer costs the resend delay (1 s), two in a row 3 s; the rest is room for
#: a process the scheduler did not run.
CALL_BOUND = 5.0


@contextmanager
def busy_cores(count: int) -> Iterator[list[subprocess.Popen]]:
    """``count`` processes that each keep a core busy (as other jobs on a shared machine do) while
    inside."""
    from eg_ros.run.supervisor import _die_with_parent

    burners = [
        subprocess.Popen(
            [sys.executable, "-c", "while True: pass"],
            stdin=subprocess.DEVNULL,
            preexec_fn=_die_with_parent,
        )
        for _ in range(count)
    ]
    try:
        yield burners
    finally:
        for burner in burners:
            burner.kill()
            burner.wait()


@dataclass
class StressResult:
    """Every service call of one stressed run: (caller, service, seconds, sends) rows, and the
    run's totals."""

    busy: int
    steps: int
    seconds: float
    calls: list[tuple[str, str, float, int]] = field(default_factory=list)
    model_transitions: int = 0
    executed_steps: int = 0

    def by_caller(self) -> dict[str, np.ndarray]:
        callers = sorted({row[0] for row in self.calls})
        return {
            caller: np.array([row[2] for row in self.calls if row[0] == caller])
            for caller in callers
        }

    def worst(self) -> tuple[str, str, float, int]:
        return max(self.calls, key=lambda row: row[2])

    def table(self) -> str:
        """Percentiles of the call latency per caller, in ms."""
        lines = [
            f"{'busy cores':>10} {'caller':>10} {'calls':>7} {'resent':>6} {'p50 ms':>8}"
            f" {'p99 ms':>8} {'p99.9 ms':>9} {'max ms':>8}"
        ]
        for caller, seconds in self.by_caller().items():
            resent = sum(1 for row in self.calls if row[0] == caller and row[3] > 1)
            p50, p99, p999, worst = np.percentile(seconds, [50, 99, 99.9, 100]) * 1e3
            lines.append(
                f"{self.busy:>10} {caller:>10} {len(seconds):>7} {resent:>6} {p50:>8.1f}"
                f" {p99:>8.1f} {p999:>9.1f} {worst:>8.1f}"
            )
        return "\n".join(lines)


def stress(
    folder: Path, busy: int, steps: int, world: str = "open_room", swap_every: float = 1.0
) -> StressResult:
    """Run the graph for ``steps`` EG/IG steps with ``busy`` cores kept busy, while a script-side
    client (GraphClient, as run_experiment.py uses) calls the services the explorer floods; every
    call is timed.

    The explorer's criterion swaps between eg and ig every ``swap_every`` s, so both gains services
    carry its answers, which Fast DDS also hands to the script's clients of them."""
    import rclpy
    from eg_ros.run.graph_client import GraphClient
    from eg_ros.run.domains import claim_domain_id, node_environment
    from eg_ros.run.supervisor import Graph
    from eg_ros_interfaces.srv import ComputeGains, GetTransitions

    (folder / "logs").mkdir(parents=True, exist_ok=True)
    # This process's client, too
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    call_log = folder / "explorer_calls.csv"
    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    graph = Graph(folder, env, respawn=False)
    try:
        with busy_cores(busy):
            for node, parameters in [
                ("gridworld", {"world": world}),
                ("model", {}),  # the others learn the world from the gridworld's map
                ("empowerment", {}),
                (
                    "explorer",
                    {
                        "criterion": "eg",
                        "horizon": 1,
                        "steps": steps,
                        "call_log": str(call_log),
                    },
                ),
            ]:
                graph.start(node, parameters)
            rclpy.init(domain_id=domain)
            client = GraphClient("stress_client")
            client.wait_ready(
                [
                    "execute",
                    "model/compute_gains",
                    "empowerment/compute_gains",
                    "model/snapshot",
                    "gridworld/transitions",
                ],
                60,
                graph.check_alive,
            )
            requests = [
                (
                    "model/compute_gains",
                    ComputeGains.Request(
                        criterion="novelty", state=0, horizon=1, gain_mode="predictive", samples=3
                    ),
                ),
                (
                    "empowerment/compute_gains",
                    ComputeGains.Request(
                        criterion="eg", state=0, horizon=1, gain_mode="predictive", samples=3
                    ),
                ),
                ("gridworld/transitions", GetTransitions.Request(first_step=0, count=10)),
                ("model/snapshot", None),
            ]
            started, swapped, criterion, k = time.monotonic(), time.monotonic(), "eg", 0
            while client.progress is None or client.progress.steps_done < steps:
                name, request = requests[k % len(requests)]
                k += 1
                if request is None:
                    client.snapshot()
                else:
                    response = client.call(name, request, timeout=60.0)
                    if not response.success:
                        raise RuntimeError(f"{name} refused a valid request: {response.message}")
                rclpy.spin_once(client, timeout_sec=0)
                graph.check_alive()
                if time.monotonic() - swapped > swap_every:
                    criterion, swapped = ("ig" if criterion == "eg" else "eg"), time.monotonic()
                    client.set_parameter("explorer", "criterion", criterion)
            seconds = time.monotonic() - started
            while not call_log.exists():
                rclpy.spin_once(client, timeout_sec=0.1)
                graph.check_alive()
                if time.monotonic() - started > seconds + 60:
                    raise TimeoutError(f"the explorer wrote no {call_log}")
            result = StressResult(busy, steps, seconds)
            result.calls += [("script", name, s, n) for name, s, n in client.call_times.rows]
            with open(call_log) as handle:
                result.calls += [
                    ("explorer", row["service"], float(row["seconds"]), int(row["sends"]))
                    for row in csv.DictReader(handle)
                ]
            result.executed_steps = len(client.transitions(steps))
            result.model_transitions = client.snapshot()["sequence"]
            client.destroy_node()
    finally:
        rclpy.try_shutdown()
        graph.stop()
        lock.close()
    return result
