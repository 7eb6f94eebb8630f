"""A run under a hostile client (test/hostile.py: random invalid or read-only requests to every
service, invalid values to every parameter, as fast as they are answered): no node dies or stops
answering, nothing hostile is accepted, and the run decides exactly as the core run does."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from eg_ros.core.explorer import ExplorerConfig, explore  # noqa: E402
from eg_ros.core.world import GridWorld  # noqa: E402
from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402
from eg_ros.run.supervisor import Graph  # noqa: E402
from eg_ros_interfaces.action import Explore  # noqa: E402
from hostile import SURFACES, HostileClient  # noqa: E402

STEPS = 200
EXPLORER = {"criterion": "eg", "horizon": 2, "seed": 5}


@pytest.mark.default_context
def test_a_run_under_a_hostile_client_decides_as_the_core_does(tmp_path):
    from eg_ros.run.graph_client import GraphClient

    (tmp_path / "logs").mkdir()
    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update({k: env[k] for k in saved})
    graph = Graph(tmp_path, env, respawn=False)
    hostile = client = None
    try:
        graph.start("gridworld", {"seed": EXPLORER["seed"]})
        graph.start("model", {})
        graph.start("empowerment", {})
        graph.start("explorer", {**EXPLORER, "steps": 0})  # idle: a goal starts it below
        rclpy.init()
        client = GraphClient("referee")
        hostile = HostileClient(seed=11, timeout=20.0)
        executor = SingleThreadedExecutor()
        executor.add_node(hostile)
        client.wait_ready(["execute", "empowerment/compute_gains"], 60, graph.check_alive)
        for surface in hostile.surface_clients.values():
            assert surface.wait_for_service(timeout_sec=60)
        action = ActionClient(client, Explore, "explore")
        goal = client.send_goal(action, Explore.Goal(steps=STEPS))
        assert goal.accepted
        result = goal.get_result_async()
        deadline = time.monotonic() + 240
        while not result.done():
            hostile.attack_once(executor.spin_until_future_complete)
            rclpy.spin_once(client, timeout_sec=0.0)
            graph.check_alive()
            assert time.monotonic() < deadline, "the run under attack did not finish"
        assert result.result().result.status == Explore.Result.SUCCEEDED
        tried = sum(hostile.tallies[s].tried for s in SURFACES)
        assert tried >= 100, tried
        assert all(hostile.tallies[s].unanswered == 0 for s in SURFACES), hostile.rows()
        transitions = client.transitions(STEPS)
        graph.check_alive()
    finally:
        for node in (hostile, client):  # no DDS entity left in this process for a later fork
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown()
        graph.stop()
        lock.close()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    core = explore(GridWorld.from_preset("open_room", seed=EXPLORER["seed"]),
                   ExplorerConfig(**EXPLORER), STEPS)
    assert np.array_equal(transitions[:, 0], core.states)
    assert np.array_equal(transitions[:, 1], core.actions)
