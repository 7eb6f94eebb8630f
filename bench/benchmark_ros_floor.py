#!/usr/bin/env python3
"""Benchmark: the cost of one rclpy service round trip between two processes on this machine.

A floor for the graph's overhead per step (bench/benchmark_graph.py): each step of the graph needs
at least two round trips (execute, compute_gains) and two topic hops (transition, model_update). A
server process with one minimal node answers `get_parameters`; the client calls it N times, waiting
in one of these ways: `spin` spins its executor until the future completes in the calling thread,
`spin_timeout` does so in slices of 0.25 s (what the explorer does, so that it notices a server
that is gone), `spin_once` loops over `spin_once()` with a 0.25 s timer in the node instead of a
timeout, and `thread` waits on an event in a second thread while the executor spins in the main
one. Prints the median and mean round trip (ms) and the client's CPU per call. Discovery stays on
this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a domain of its own."""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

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


STYLES = ("spin", "spin_timeout", "spin_once", "thread")


def time_calls(calls: int, style: str) -> tuple[list[float], float]:
    """Round-trip times (s) of ``calls`` calls waited for in ``style``, and the client's CPU
    seconds per call (the thread style's includes its spinning thread)."""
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
    if style == "spin_once":
        node.create_timer(0.25, lambda: None)  # bounds each wait, as a timeout would
    seconds = []
    cpu_started = time.process_time()
    for _ in range(calls):
        started = time.perf_counter()
        future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
        if style == "thread":
            answered = threading.Event()
            future.add_done_callback(lambda _: answered.set())
            answered.wait()
        elif style == "spin_timeout":
            while not future.done():
                executor.spin_until_future_complete(future, timeout_sec=0.25)
        elif style == "spin_once":
            while not future.done():
                executor.spin_once()
        else:
            executor.spin_until_future_complete(future)
        seconds.append(time.perf_counter() - started)
    cpu_per_call = (time.process_time() - cpu_started) / calls
    executor.shutdown(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    return seconds, cpu_per_call


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument(
        "--repeats", type=int, default=1, help="rounds over every style, alternating"
    )
    parser.add_argument("--style", choices=STYLES, default=None, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.style:  # the client, inside the set-up environment
        seconds, cpu_per_call = time_calls(arguments.calls, arguments.style)
        print(
            f"{arguments.style}: median {statistics.median(seconds) * 1e3:.3f} ms, "
            f"mean {statistics.mean(seconds) * 1e3:.3f} ms over {len(seconds)} round trips; "
            f"client CPU {cpu_per_call * 1e3:.3f} ms a call"
        )
        return 0
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = env.get("EG_ROS_FLOOR_DOMAIN", "87")
    server = subprocess.Popen([sys.executable, "-c", SERVER], env=env)
    try:
        for _ in range(arguments.repeats):
            for style in STYLES:
                subprocess.run(
                    [sys.executable, __file__, "--calls", str(arguments.calls), "--style", style],
                    env=env,
                    check=True,
                )
    finally:
        server.terminate()
        server.wait(timeout=10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
