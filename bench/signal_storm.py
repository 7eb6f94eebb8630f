#!/usr/bin/env python3
"""Stop busy nodes with SIGINT at random moments, over and over: each round starts --nodes
processes, each a node run by eg_ros.nodes.executor.spin() that publishes to itself and the others
every millisecond, then signals all of them at once after a random 0.2 to 1.5 s, as a launch's
Ctrl-C does. Every node must exit 0 within 20 s; prints each other ending with its last output
(a node still running after 20 s counts as "hung", and its threads' stacks are printed), and the
count of every exit code.

The nodes take the signal in their own thread (stop_when_signalled). With rclpy's own handler,
which shuts the context down from a thread of its own, rclpy's EventsExecutor.spin_once failed now
and then under the spin; --rclpy-handler runs the nodes that way, for comparison."""

from __future__ import annotations

import argparse
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402
from cpu_load import busy_cores  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402

NODE = """
import faulthandler, signal, sys
faulthandler.register(signal.SIGUSR1, all_threads=True)  # a hung node's stacks, for the report
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
from eg_ros.nodes import executor

if sys.argv[2] == "rclpy":  # rclpy's handler, as before stop_when_signalled
    init = rclpy.init
    executor.stop_when_signalled = executor.StopRequest  # installed nowhere: never asked
    rclpy.init = lambda args=None, signal_handler_options=None: init(args=args)

def make_node():
    node = Node(f"busy_{sys.argv[1]}")
    pub = node.create_publisher(String, "chatter", 10)
    node.create_subscription(String, "chatter", lambda msg: None, 10)
    node.create_timer(0.001, lambda: pub.publish(String(data="x" * 100)))
    print("ready", flush=True)
    return node

def main():
    code = executor.spin(make_node)
    print(f"spin returned {code}", flush=True)
    return code

executor.exit_with(main)  # as the nodes' console scripts end
"""


def one_round(env: dict, nodes: int, handler: str) -> list[tuple[int | str, str]]:
    """Start ``nodes`` busy nodes, signal them together; each one's (exit code, output)."""
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", NODE, str(index), handler],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for index in range(nodes)
    ]
    for process in processes:
        process.stdout.readline()
    time.sleep(random.uniform(0.2, 1.5))
    for process in processes:
        process.send_signal(signal.SIGINT)
    endings = []
    for process in processes:
        try:
            code: int | str = process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGUSR1)
            time.sleep(1.0)
            process.kill()
            process.wait()
            code = "hung"
        endings.append((code, process.stdout.read()))
    return endings


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--nodes", type=int, default=3, help="nodes a round (default 3)")
    parser.add_argument("--load", type=int, default=0, help="cores kept busy meanwhile")
    parser.add_argument(
        "--rclpy-handler", action="store_true", help="the nodes use rclpy's signal handler"
    )
    arguments = parser.parse_args()
    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    env["PYTHONPATH"] = f"{ROOT}:{env.get('PYTHONPATH', '')}"
    handler = "rclpy" if arguments.rclpy_handler else "eg_ros"
    codes: dict[int | str, int] = {}
    with lock, busy_cores(arguments.load):
        for round_ in range(1, arguments.rounds + 1):
            for code, output in one_round(env, arguments.nodes, handler):
                codes[code] = codes.get(code, 0) + 1
                if code != 0:
                    print(f"round {round_}: exit {code}\n{output[-1500:]}", flush=True)
            if round_ % 25 == 0:
                print(f"{round_} rounds: exit codes {codes}", flush=True)
    stops = sum(codes.values())
    print(f"{handler} handler: {stops} stops, exit codes {codes}")
    return 0 if set(codes) == {0} else 1


if __name__ == "__main__":
    raise SystemExit(main())
