#!/usr/bin/env python3
"""The graph under a hostile client for --minutes (10 by default): random invalid or read-only
requests to every service and invalid values to every parameter (test/hostile.py), as fast as they
are answered, while the explorer explores an `explore` goal until cancelled.

Prints each node's memory (VmRSS) over time, which must stay flat; the hostile client's tally per
surface (tried, refused, answered, unanswered) with its answers' latency; the explorer's own
calls' latency under attack; respawns (none); the transitions the model lost (none); and whether
the run decided exactly as the core run of the same steps. With --figure, draws the tallies per
surface and the memory over time. Exit 1 if a node died, a request went unanswered, a transition
was lost or the decisions differ."""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "scripts"), str(ROOT / "test")]
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

import numpy as np  # noqa: E402


def resident_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--every", type=float, default=30.0, help="seconds between memory samples")
    parser.add_argument("--horizon", type=int, default=2)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--figure", type=Path, help="PNG of the tallies and the memory")
    arguments = parser.parse_args()

    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    from eg_ros.core.explorer import ExplorerConfig, explore
    from eg_ros.core.world import GridWorld
    from eg_ros.run.domains import claim_domain_id, node_environment
    from eg_ros.run.graph_client import GraphClient
    from eg_ros.run.supervisor import Graph
    from eg_ros_interfaces.action import Explore
    from hostile import SURFACES, HostileClient

    folder = Path(f"/tmp/eg_ros_hostile_{os.getpid()}")
    (folder / "logs").mkdir(parents=True)
    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    explorer = {"criterion": "eg", "horizon": arguments.horizon, "seed": arguments.seed}
    graph = Graph(folder, env, respawn=True)
    # The records a run keeps, as run_experiment.py gives them: the nodes hold no history.
    graph.start(
        "gridworld", {"seed": arguments.seed, "world_record": str(folder / "world.sqlite")}
    )
    graph.start("model", {"model_record": str(folder / "model.sqlite")})
    graph.start("empowerment", {})
    calls = folder / "explorer_calls.csv"
    graph.start("explorer", {**explorer, "steps": 0, "call_log": str(calls)})
    rclpy.init()
    samples = []
    try:
        client = GraphClient("referee")
        hostile = HostileClient(seed=arguments.seed, timeout=60.0)
        executor = SingleThreadedExecutor()
        executor.add_node(hostile)
        client.wait_ready(["execute", "empowerment/compute_gains"], 60, graph.check_alive)
        action = ActionClient(client, Explore, "explore")
        goal = client.send_goal(action, Explore.Goal(steps=0))
        assert goal.accepted, "the explore goal was rejected"
        started = last_sample = time.monotonic()
        end = started + 60 * arguments.minutes

        def sample() -> None:
            step = client.progress.steps_done if client.progress is not None else 0
            samples.append((
                time.monotonic() - started,
                step,
                {node: resident_mib(p.pid) for node, p in graph.processes.items()},
            ))

        sample()
        while time.monotonic() < end:
            hostile.attack_once(executor.spin_until_future_complete)
            rclpy.spin_once(client, timeout_sec=0.0)
            graph.check_alive()
            if time.monotonic() - last_sample >= arguments.every:
                last_sample = time.monotonic()
                sample()
        sample()
        cancelled = goal.cancel_goal_async()
        rclpy.spin_until_future_complete(client, cancelled, timeout_sec=60)
        outcome = goal.get_result_async()
        rclpy.spin_until_future_complete(client, outcome, timeout_sec=60)
        steps = int(outcome.result().result.steps_done)
        transitions = client.transitions(steps)
        lost = steps - client.snapshot(steps, graph.check_alive)["sequence"]
        graph.check_alive()
        respawns = dict(graph.respawns)
    finally:
        rclpy.try_shutdown()
        graph.stop()
        lock.close()
    core = explore(
        GridWorld.from_preset("open_room", seed=arguments.seed), ExplorerConfig(**explorer), steps
    )
    same = np.array_equal(transitions[:, 0], core.states) and np.array_equal(
        transitions[:, 1], core.actions
    )
    print(f"{arguments.minutes:g} min under attack: {steps} steps of EG T={arguments.horizon}")
    print("\nmemory (MiB) of each node over time:")
    nodes = list(samples[0][2])
    print("| s | step | " + " | ".join(nodes) + " |")
    for seconds, step, memory in samples:
        cells = " | ".join(f"{memory[n]:.1f}" for n in nodes)
        print(f"| {seconds:.0f} | {step} | {cells} |")
    print("\nthe hostile client, per surface:")
    print("| surface | tried | refused | answered | unanswered | resent | p50 / p99 / max ms |")
    for row in hostile.rows():
        print(
            f"| {row['surface']} | {row['tried']} | {row['refused']} | {row['answered']} |"
            f" {row['unanswered']} | {row['resent']} | {row['p50_ms']:.1f} /"
            f" {row['p99_ms']:.1f} / {row['max_ms']:.1f} |"
        )
    with open(calls) as handle:
        seconds = np.array([float(row["seconds"]) for row in csv.DictReader(handle)]) * 1e3
    p50, p99, worst = np.percentile(seconds, [50, 99, 100])
    print(
        f"\nthe explorer's {len(seconds)} calls under attack: p50 {p50:.1f} ms, p99 {p99:.1f} ms,"
        f" max {worst:.1f} ms"
    )
    print(
        f"respawns: {respawns or 'none'}; transitions lost by the model: {lost}; decisions equal"
        f" to the core's: {same}"
    )
    if arguments.figure is not None:
        title = f"{arguments.minutes:g} min, {steps} steps"
        draw(arguments.figure, hostile.rows(), samples, title)
        print(f"figure: {arguments.figure}")
    unanswered = sum(hostile.tallies[s].unanswered for s in SURFACES)
    return 0 if same and not respawns and unanswered == 0 and lost == 0 else 1


def draw(path: Path, rows: list[dict], samples: list, title: str) -> None:
    """Per surface: requests tried, refused, answered and unanswered (log scale); each node's
    memory (MiB) against time (s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (tallies, memory) = plt.subplots(1, 2, figsize=(12, 4.2), width_ratios=(1.6, 1))
    kinds = ("tried", "refused", "answered", "unanswered")
    x = np.arange(len(rows))
    for k, kind in enumerate(kinds):
        counts = [row[kind] for row in rows]
        bars = tallies.bar(x + (k - 1.5) * 0.2, counts, 0.2, label=kind)
        # Each count written on its bar: a zero (no unanswered request) must read as 0.
        tallies.bar_label(bars, [str(c) for c in counts], fontsize=6, rotation=90, padding=2)
    tallies.set_xticks(x, [row["surface"] for row in rows], rotation=35, ha="right", fontsize=8)
    tallies.set_ylabel("requests")
    tallies.set_ylim(top=1.25 * max(row["tried"] for row in rows))
    tallies.set_title(f"the hostile client per surface ({title})", fontsize=10)
    tallies.legend(fontsize=8, ncol=4, loc="upper center")
    seconds = [s for s, _, _ in samples]
    for node in samples[0][2]:
        memory.plot(seconds, [m[node] for _, _, m in samples], marker=".", label=node)
    memory.set_ylim(0, 1.3 * max(max(m.values()) for _, _, m in samples))
    memory.set_xlabel("s under attack")
    memory.set_ylabel("resident memory (MiB)")
    memory.set_title("each node's memory", fontsize=10)
    memory.legend(fontsize=8, ncol=2, loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
