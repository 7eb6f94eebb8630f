#!/usr/bin/env python3
"""The cause of the lost service answers, in three processes and no eg_ros node: a server, a client
that keeps calling it, and a client that sends one request and is then not scheduled for a while
(as on a busy machine). Fast DDS hands every answer of a service to every client of it; with the
services default history (KEEP_LAST 10) the flood pushes the idle client's own answer out of its
reader before it takes it.

    python3 bench/service_loss.py [--trials 10] [--pause 0.3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402


def serve() -> None:
    import rclpy
    from rcl_interfaces.srv import GetParameterTypes

    rclpy.init()
    node = rclpy.create_node("loss_server")
    node.create_service(GetParameterTypes, "busy", lambda request, response: response)
    rclpy.spin(node)


def flood() -> None:
    import rclpy
    from rcl_interfaces.srv import GetParameterTypes

    rclpy.init()
    node = rclpy.create_node("loss_flooder")
    client = node.create_client(GetParameterTypes, "busy")
    client.wait_for_service(timeout_sec=30)
    while True:
        rclpy.spin_until_future_complete(
            node, client.call_async(GetParameterTypes.Request()), timeout_sec=5
        )


def idle_client(qos_name: str, trials: int, pause: float) -> int:
    """How many of ``trials`` answers a client loses that takes nothing for ``pause`` s after each
    request."""
    import rclpy
    from rcl_interfaces.srv import GetParameterTypes
    from rclpy.qos import qos_profile_services_default
    from eg_ros.nodes.qos import SERVICE_QOS

    qos = {"services default": qos_profile_services_default, "SERVICE_QOS": SERVICE_QOS}[qos_name]
    node = rclpy.create_node("loss_idle")
    lost = 0
    for _ in range(trials):
        client = node.create_client(GetParameterTypes, "busy", qos_profile=qos)
        client.wait_for_service(timeout_sec=30)
        time.sleep(0.5)  # discovery settled both ways
        future = client.call_async(GetParameterTypes.Request())
        time.sleep(pause)  # not scheduled: nothing is taken
        rclpy.spin_until_future_complete(node, future, timeout_sec=3)
        if not future.done():
            lost += 1
            client.remove_pending_request(future)
        node.destroy_client(client)
    node.destroy_node()
    return lost


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--role", choices=["server", "flooder"], help=argparse.SUPPRESS)
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument(
        "--pause", type=float, default=0.3, help="seconds the idle client takes nothing"
    )
    arguments = parser.parse_args()
    if arguments.role:
        from rclpy.executors import ExternalShutdownException

        try:
            {"server": serve, "flooder": flood}[arguments.role]()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # terminated by the parent: the end of its role
        raise SystemExit(0)
    from eg_ros.run.domains import claim_domain_id, node_environment

    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    os.environ.update(
        {key: env[key] for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    )
    import rclpy

    rclpy.init()
    server = subprocess.Popen([sys.executable, __file__, "--role", "server"], env=env)
    flooder = None
    try:
        print(f"{'other client':>13} {'idle client QoS':>17} {'lost':>8}")
        for flooding in (False, True):
            if flooding:
                flooder = subprocess.Popen(
                    [sys.executable, __file__, "--role", "flooder"], env=env
                )
                time.sleep(3)
            for qos_name in ("services default", "SERVICE_QOS"):
                lost = idle_client(qos_name, arguments.trials, arguments.pause)
                print(
                    f"{'flooding' if flooding else 'none':>13} {qos_name:>17} {lost:>3} of"
                    f" {arguments.trials}",
                    flush=True,
                )
    finally:
        for process in (flooder, server):
            if process is not None:
                process.terminate()
                process.wait()
        rclpy.try_shutdown()
        lock.close()
