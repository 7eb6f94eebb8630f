#!/usr/bin/env python3
"""Benchmark: the per-step floor of the graph's design in rclpy, with no science in it.

Four processes in the graph's topology, with its message types, QoS and waiting, doing nothing
else: an *execute* server that answers with a transition and publishes it (gridworld), a relay that
turns each transition into a model update (model), a *compute_gains* server that mirrors the
``transition`` stream and waits, as a coroutine, for the transition it is told to expect, then
answers five zero gains (empowerment), and a client that executes a step and then asks for gains,
spinning until each future completes (explorer). No world, no posterior, no Blahut-Arimoto, no
anticipation, no record, no progress messages. What a step costs here is what the design costs in
rclpy over Fast DDS on this machine; bench/benchmark_graph.py measures the real graph against the
core.

``--design relay`` has the empowerment process wait for the model's ``model_update`` instead, one
topic hop later. Two more leave the graph's service contract: ``--design topic_pairs`` keeps the
topology but replaces each service by a request topic and an answer topic, and ``--design topics``
makes a step three one-way hops (explorer -> gridworld ``action``, gridworld -> empowerment
``transition``, empowerment -> explorer ``gains``).

``--executor single`` runs every process on rclpy's SingleThreadedExecutor instead of the
EventsExecutor the nodes use (eg_ros.nodes.executor.make_executor), to compare the two side by
side.

Prints the median and mean per step (ms) and each process's CPU time per step. Discovery stays on
this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a domain of its own (EG_ROS_FLOOR_DOMAIN,
default 88)."""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import bootstrap  # noqa: E402

ROLES = ("gridworld", "model", "empowerment", "explorer")


def run_role(role: str, steps: int, design: str = "graph", executor_kind: str = "events") -> None:
    import rclpy
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from eg_ros.nodes.executor import serve
    from eg_ros.nodes.gate import SequenceGate
    from eg_ros.nodes.qos import STREAM_QOS
    from eg_ros_interfaces.msg import ModelUpdate, Transition
    from eg_ros_interfaces.srv import ComputeGains, Execute

    rclpy.init()
    node = Node(f"floor_{role}")
    executor = EventsExecutor() if executor_kind == "events" else SingleThreadedExecutor()
    executor.add_node(node)
    if role == "gridworld":
        publisher = node.create_publisher(Transition, "transition", STREAM_QOS)

        def execute(request, response):
            response.transition.step, response.transition.action = request.step, request.action
            publisher.publish(response.transition)
            response.success = True
            return response

        node.create_service(Execute, "execute", execute)
        if design in ("topics", "topic_pairs"):
            executed = node.create_publisher(Transition, "executed", STREAM_QOS)

            def act(msg):
                transition = Transition(step=msg.step, action=msg.action)
                publisher.publish(transition)
                if design == "topic_pairs":
                    executed.publish(transition)

            node.create_subscription(Transition, "action", act, STREAM_QOS)
    elif role == "model":
        publisher = node.create_publisher(ModelUpdate, "model_update", STREAM_QOS)

        def relay(msg):
            publisher.publish(ModelUpdate(sequence=msg.step + 1, transition=msg))

        node.create_subscription(Transition, "transition", relay, STREAM_QOS)
    elif role == "empowerment":
        group, mirrored = ReentrantCallbackGroup(), SequenceGate()
        if design in ("graph", "topic_pairs"):
            node.create_subscription(
                Transition,
                "transition",
                lambda msg: mirrored.set(int(msg.step) + 1),
                STREAM_QOS,
                callback_group=group,
            )
        elif design == "topics":
            gains = node.create_publisher(ModelUpdate, "gains", STREAM_QOS)
            node.create_subscription(
                Transition,
                "transition",
                lambda msg: gains.publish(ModelUpdate(sequence=msg.step + 1)),
                STREAM_QOS,
            )
        else:
            node.create_subscription(
                ModelUpdate,
                "model_update",
                lambda msg: mirrored.set(int(msg.sequence)),
                STREAM_QOS,
                callback_group=group,
            )
        if design == "topic_pairs":
            gains = node.create_publisher(ModelUpdate, "gains", STREAM_QOS)

            async def answer(msg):
                await mirrored.reached(int(msg.sequence), 10.0)
                gains.publish(ModelUpdate(sequence=msg.sequence))

            node.create_subscription(
                ModelUpdate, "gains_request", answer, STREAM_QOS, callback_group=group
            )

        async def compute_gains(request, response):
            response.success = await mirrored.reached(int(request.expected_sequence), 10.0)
            response.gains = [0.0] * 5
            return response

        node.create_service(ComputeGains, "compute_gains", compute_gains, callback_group=group)
        node.create_timer(0.1, mirrored.expire, callback_group=group)
    if role != "explorer":
        try:
            serve(executor, node.context)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return
    execute_client = node.create_client(Execute, "execute")
    gains_client = node.create_client(ComputeGains, "compute_gains")
    for client in (execute_client, gains_client):
        if not client.wait_for_service(timeout_sec=20.0):
            raise SystemExit(f"{client.srv_name} did not come up within 20 s")
    time.sleep(1.0)  # let the topics match too

    def wait(future) -> None:
        # In slices, as the explorer waits (and EventsExecutor needs a timeout)
        while not future.done():
            executor.spin_until_future_complete(future, timeout_sec=0.25)

    seconds = []
    if design in ("topics", "topic_pairs"):
        from rclpy.task import Future

        actions = node.create_publisher(Transition, "action", STREAM_QOS)
        requests = node.create_publisher(ModelUpdate, "gains_request", STREAM_QOS)
        pending: list[Future] = []

        def answered(msg) -> None:
            pending[-1].set_result(msg)

        node.create_subscription(ModelUpdate, "gains", answered, STREAM_QOS)
        node.create_subscription(Transition, "executed", answered, STREAM_QOS)
        time.sleep(1.0)  # let the new topics match

        def exchange(publisher, msg):
            pending.append(Future())
            publisher.publish(msg)
            wait(pending[-1])
            return pending[-1].result()

        for step in range(steps):
            started = time.perf_counter()
            action = Transition(step=step, action=step % 5)
            if design == "topic_pairs":  # execute, then ask for gains
                exchange(actions, action)
                gains = exchange(requests, ModelUpdate(sequence=step + 1))
            else:  # the action brings the gains back
                gains = exchange(actions, action)
            if gains.sequence != step + 1:
                raise SystemExit(f"step {step}: gains for {gains.sequence} arrived")
            seconds.append(time.perf_counter() - started)
    for step in range(steps if design in ("graph", "relay") else 0):
        started = time.perf_counter()
        future = execute_client.call_async(Execute.Request(step=step, action=step % 5))
        wait(future)
        future = gains_client.call_async(
            ComputeGains.Request(criterion="eg", state=0, expected_sequence=step + 1)
        )
        wait(future)
        if not future.result().success:
            raise SystemExit(f"step {step}: the update did not arrive")
        seconds.append(time.perf_counter() - started)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    print(
        f"per step: median {statistics.median(seconds) * 1e3:.3f} ms, mean"
        f" {statistics.mean(seconds) * 1e3:.3f} ms over {steps} steps; explorer CPU"
        f" {(usage.ru_utime + usage.ru_stime) / steps * 1e3:.3f} ms/step (start-up included)"
    )


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a running process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument(
        "--design",
        choices=("graph", "relay", "topic_pairs", "topics"),
        default="graph",
        help=(
            "graph: the graph's topology; relay: the empowerment process waits for the model's"
            " updates; topic_pairs: the graph's, each service a pair of topics; topics: three"
            " one-way hops a step, no service"
        ),
    )
    parser.add_argument(
        "--executor",
        choices=("events", "single"),
        default="events",
        help="events: rclpy's EventsExecutor, as the nodes use; single: SingleThreadedExecutor",
    )
    parser.add_argument("--role", choices=ROLES, default=None, help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.role:  # one process of the skeleton
        run_role(arguments.role, arguments.steps, arguments.design, arguments.executor)
        return 0
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = env.get("EG_ROS_FLOOR_DOMAIN", "88")
    servers = {
        role: subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--role",
                role,
                "--design",
                arguments.design,
                "--executor",
                arguments.executor,
            ],
            env=env,
        )
        for role in ROLES[:3]
    }
    try:
        before = {role: cpu_seconds(process.pid) for role, process in servers.items()}
        subprocess.run(
            [
                sys.executable,
                __file__,
                "--role",
                "explorer",
                "--steps",
                str(arguments.steps),
                "--executor",
                arguments.executor,
                "--design",
                arguments.design,
            ],
            env=env,
            check=True,
        )
        for role, process in servers.items():
            print(
                f"  {role}: CPU"
                f" {(cpu_seconds(process.pid) - before[role]) / arguments.steps * 1e3:.3f} ms/step"
            )
    finally:
        for process in servers.values():
            process.terminate()
        for process in servers.values():
            process.wait(timeout=10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
