#!/usr/bin/env python3
"""Benchmark: the cost of one rclpy service round trip between two processes on this machine.

A floor for the graph's overhead per step (scripts/benchmark_graph.py): each step of the graph needs at least
two round trips (execute, compute_gains) and two topic hops (transition, model_update). A server process with
one minimal node answers `get_parameters`; the client calls it N times, waiting the two ways an rclpy client
can: spinning its executor until the future completes in the calling thread (what the explorer does), and
waiting on an event in a second thread while the executor spins in the main one. Prints medians (ms).
Discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a domain of its own.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bootstrap  # noqa: E402

SERVER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
rclpy.init()
node = Node("floor_server")
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def time_calls(calls: int, style: str) -> list[float]:
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    rclpy.init()
    node = Node("floor_client")
    client = node.create_client(GetParameters, "/floor_server/get_parameters")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    if not client.wait_for_service(timeout_sec=20.0):
        raise SystemExit("the server did not come up within 20 s")
    if style == "thread":
        threading.Thread(target=executor.spin, daemon=True).start()
    seconds = []
    for _ in range(calls):
        started = time.perf_counter()
        future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
        if style == "thread":
            answered = threading.Event()
            future.add_done_callback(lambda _: answered.set())
            answered.wait()
        else:
            executor.spin_until_future_complete(future)
        seconds.append(time.perf_counter() - started)
    executor.shutdown(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--style", choices=("spin", "thread"), default=None, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.style:                                   # the client, inside the set-up environment
        seconds = time_calls(arguments.calls, arguments.style)
        print(f"{arguments.style}: median {statistics.median(seconds) * 1e3:.3f} ms, "
              f"mean {statistics.mean(seconds) * 1e3:.3f} ms over {len(seconds)} round trips")
        return 0
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = env.get("EG_ROS_FLOOR_DOMAIN", "87")
    server = subprocess.Popen([sys.executable, "-c", SERVER], env=env)
    try:
        for style in ("spin", "thread"):
            subprocess.run([sys.executable, __file__, "--calls", str(arguments.calls), "--style", style], env=env,
                           check=True)
    finally:
        server.terminate()
        server.wait(timeout=10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
