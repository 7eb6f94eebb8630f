"""Bad input to the nodes: each refused with a message naming the problem, and nothing lost.

At start, a node given a bad parameter exits with code 2 and says why (in process, and as a process
for two cases); at run time, `ros2 param set` with a bad value is refused with the reason and the
node keeps its old value; bad service requests are answered with success = false and the node keeps
serving. Each graph on a ROS_DOMAIN_ID of its own."""

from __future__ import annotations

import importlib
import json
import subprocess
import time

import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402
from eg_ros.run.supervisor import executable  # noqa: E402

# The running graph fixture, shared with test_graph.
from test_graph import graph, set_parameter, wait_for_progress  # noqa: E402,F401


@pytest.fixture(scope="module")
def start_env():
    domain, lock = claim_domain_id(None)
    yield node_environment(domain)
    lock.close()


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("maps")
    side = 14  # 144 free cells
    files = {
        "ragged": "#####\n#..#\n#####\n",
        "unknown": "#####\n#.X.#\n#####\n",
        "no_free": "###\n###\n",
        "huge": (
            "\n".join(["#" * side] + ["#" + "." * (side - 2) + "#"] * (side - 2) + ["#" * side])
            + "\n"
        ),
    }
    paths = {}
    for name, text in files.items():
        paths[name] = folder / f"{name}.txt"
        paths[name].write_text(text)
    paths["no_image"] = folder / "no_image.yaml"
    paths["no_image"].write_text("image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    return paths


START_CASES = [
    (
        "gridworld",
        {"world": "/nowhere/map.txt"},
        "no built-in map or file named '/nowhere/map.txt'",
    ),
    ("gridworld", {"world": "@ragged"}, "line 2"),
    ("gridworld", {"world": "@unknown"}, "'X'"),
    ("gridworld", {"world": "@no_free"}, "has no free cell"),
    ("gridworld", {"world": "@huge", "max_free_cells": 100}, "more than max_free_cells = 100"),
    ("gridworld", {"world": "@no_image"}, "key 'image': no image file"),
    ("gridworld", {"cell_size": -1.0}, "cell_size = -1.0 must be a number > 0"),
    (
        "gridworld",
        {"map_topic": "/map", "free_thresh": 0.7},
        "free_thresh 0.7 must be below occupied_thresh 0.65",
    ),
    ("gridworld", {"noise": '{"up": 1.5}'}, "is not a probability; give a value in [0, 1]"),
    ("gridworld", {"noise": "stormy"}, "unknown noise preset 'stormy'"),
    ("gridworld", {"seed": -4}, "seed = -4 must be a whole number >= 0"),
    ("gridworld", {"seed": "four"}, "seed"),
    (
        "gridworld",
        {"world": "gymnasium:Nope-v0"},
        "NameNotFound: Environment `Nope` doesn't exist",
    ),
    ("gridworld", {"world": "gymnasium:Blackjack-v1"}, "must both be Discrete"),
    (
        "gridworld",
        {"world": "gymnasium:FrozenLake-v1", "world_options": '{"map_nam": "8x8"}'},
        "unexpected keyword argument 'map_nam'",
    ),
    ("model", {"alpha": 0.0}, "alpha = 0.0 must be a number > 0"),
    ("model", {"alpha": -1.0}, "alpha = -1.0 must be a number > 0"),
    ("model", {"support": "nearby"}, "unknown support 'nearby'"),
    ("empowerment", {"tolerance": -1.0}, "tolerance = -1.0 must be a number > 0"),
    ("empowerment", {"units": "furlongs"}, "unknown units 'furlongs'"),
    ("empowerment", {"max_iterations": 0}, "max_iterations = 0 must be a whole number >= 1"),
    ("explorer", {"criterion": "telepathy"}, "unknown criterion 'telepathy'"),
    ("explorer", {"horizon": 0}, "horizon = 0 must be a whole number from 1 to 22"),
    ("explorer", {"horizon": 23}, "horizon = 23 must be a whole number from 1 to 22"),
    ("explorer", {"horizon": "three"}, "horizon"),
    ("explorer", {"steps": -5}, "steps = -5 must be a whole number >= 0"),
    ("explorer", {"samples": 0}, "samples = 0 must be a whole number from 1"),
]


def ros_arguments(parameters: dict) -> list[str]:
    arguments = ["--ros-args"]
    for key, value in parameters.items():
        # Strings quoted as YAML, the way the orchestration script passes them.
        quoted = key in ("noise", "world", "world_options")
        arguments += ["-p", f"{key}:={json.dumps(value) if quoted else value}"]
    return arguments


@pytest.mark.default_context
@pytest.mark.parametrize(
    "node, parameters, message",
    START_CASES,
    ids=[f"{n}-{'-'.join(map(str, p.values()))}"[:60] for n, p, _ in START_CASES],
)
def test_a_node_refuses_bad_parameters_at_start(
    maps, monkeypatch, capsys, node, parameters, message
):
    # In process: the node's own main(), as `ros2 run` calls it, on a domain of its own.
    domain, lock = claim_domain_id(None)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    parameters = {
        k: str(maps[v[1:]]) if isinstance(v, str) and v.startswith("@") else v
        for k, v in parameters.items()
    }
    try:
        code = importlib.import_module(f"eg_ros.nodes.{node}_node").main(ros_arguments(parameters))
    finally:
        lock.close()
    output = capsys.readouterr().out
    assert code == 2, output[-2000:]
    assert f"[{node}] cannot start: " in output and message in output, output[-2000:]


@pytest.mark.parametrize(
    "node, parameters, message",
    [
        ("gridworld", {"noise": "stormy"}, "unknown noise preset 'stormy'"),
        ("explorer", {"horizon": "three"}, "horizon"),
    ],
)
def test_a_node_process_with_a_bad_parameter_exits_2_and_says_why(
    start_env, node, parameters, message
):
    result = subprocess.run(
        [str(executable(node)), *ros_arguments(parameters)],
        env=start_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 2, output[-2000:]
    assert f"[{node}] cannot start:" in output and message in output, output[-2000:]
    assert "Traceback" not in output


def explorer_beside_a_gridworld(start_env, parameters: dict) -> tuple[int, str]:
    """An explorer process with ``parameters`` beside a gridworld (seed 3) and nothing else: its
    exit code and output."""
    gridworld = subprocess.Popen(
        [str(executable("gridworld")), "--ros-args", "-p", "seed:=3"],
        env=start_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        result = subprocess.run(
            [str(executable("explorer")), *ros_arguments(parameters)],
            env=start_env,
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        gridworld.terminate()
        gridworld.wait(timeout=10)
    return result.returncode, result.stdout + result.stderr


def test_a_horizon_too_large_for_the_world_is_refused_once_the_explorer_learns_it(start_env):
    # Before the world is known a horizon of 14 might fit (two actions); the open room's five
    # actions and 81 states do not: exit 2, with the bound.
    code, output = explorer_beside_a_gridworld(start_env, {"horizon": 14})
    assert code == 2, output[-2000:]
    assert "[explorer] cannot start: horizon 14 needs 6 channel(s) of 5^14" in output


def test_an_explorer_that_cannot_go_on_exits_non_zero_and_says_why(start_env):
    # A gridworld but no model: the first ig request finds no server. After its retries the
    # explorer must end (exit 1) with the reason, not stay up idle while a supervisor waits for
    # progress.
    code, output = explorer_beside_a_gridworld(
        start_env, {"criterion": "ig", "steps": 10, "max_attempts": 2, "max_backoff": 0.2}
    )
    assert code == 1, output
    assert "exploration stopped: model/compute_gains: no answer after 2 attempts" in output


def test_a_transition_that_does_not_fit_the_model_is_not_applied_and_the_model_keeps_serving(
    start_env, tmp_path
):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from eg_ros.core.world import GridWorld
    from eg_ros.nodes.calls import call_until_answered
    from eg_ros.nodes.messages import shape_to_msg
    from eg_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS, STREAM_QOS
    from eg_ros_interfaces.msg import Transition, WorldInfo
    from eg_ros_interfaces.srv import GetSnapshot

    log = tmp_path / "model.log"
    context = rclpy.Context()  # this module's graph fixture holds the default one
    rclpy.init(context=context, domain_id=int(start_env["ROS_DOMAIN_ID"]))
    model = None
    try:
        node = rclpy.create_node("unfit_client", context=context)
        # The gridworld's world, from which the model learns its 81 states.
        world_pub = node.create_publisher(WorldInfo, "world", LATCHED_QOS)
        shape = GridWorld.from_preset("open_room").shape
        world_pub.publish(shape_to_msg(shape, node.get_clock().now().to_msg()))
        model = subprocess.Popen(
            [str(executable("model"))],
            env=start_env,
            stdout=open(log, "w"),
            stderr=subprocess.STDOUT,
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        snapshot = node.create_client(GetSnapshot, "model/snapshot", qos_profile=SERVICE_QOS)
        assert snapshot.wait_for_service(timeout_sec=60)
        publisher = node.create_publisher(Transition, "transition", STREAM_QOS)
        # The room has 81 states
        unfit = Transition(step=0, state=0, action=1, next_state=500, reset_to=-1)
        deadline = time.monotonic() + 30
        while "does not fit this model of 81 states" not in log.read_text():
            publisher.publish(unfit)
            executor.spin_once(timeout_sec=0.2)
            assert time.monotonic() < deadline and model.poll() is None, log.read_text()
        response, _ = call_until_answered(
            snapshot,
            GetSnapshot.Request(),
            executor.spin_until_future_complete,
            1.0,
            time.monotonic() + 30,
        )
        # Not applied; serving
        assert response is not None and response.sequence == 0 and model.poll() is None
        assert log.read_text().count("does not fit") == 1 and "Traceback" not in log.read_text()
    finally:
        rclpy.shutdown(context=context)
        if model is not None:
            model.terminate()
            model.wait(timeout=10)


def test_every_node_refuses_bad_values_at_run_time_and_keeps_its_own(graph):  # noqa: F811
    running, client = graph
    cases = [
        ("gridworld", "seed", 7, "read-only"),
        ("model", "alpha", "0.5", "read-only"),
        ("model", "support", "neighbours", "read-only"),
        ("empowerment", "units", "furlongs", "unknown units 'furlongs'"),
        ("empowerment", "stopping", "soon", "unknown stopping 'soon'"),
        ("explorer", "horizon", "three", "Wrong parameter type"),
        ("explorer", "samples", 0, "samples = 0"),
        ("explorer", "steps", 5, "read-only"),
        # Work bounds, refused at once (2**40 once froze the explorer computing 5**horizon).
        ("explorer", "horizon", 2**40, f"horizon = {2**40} must be a whole number from 1 to 22"),
        ("explorer", "horizon", 12, "horizon 12 needs 6 channel(s) of 5^12 = 244140625"),
        ("empowerment", "landscape_horizon", 2**40, "must be a whole number from 1 to 22"),
    ]
    for node, name, value, reason in cases:
        result = set_parameter(client, node, name, value)
        assert not result.successful and reason in result.reason, (node, name, result.reason)
    assert set_parameter(client, "empowerment", "units", "bits").successful
    from eg_ros_interfaces.srv import ComputeGains

    answer = client.call(
        "empowerment/compute_gains",
        ComputeGains.Request(
            criterion="eg", state=3, horizon=1, samples=3, gain_mode="predictive"
        ),
    )
    # An accepted value takes effect
    assert answer.success and answer.units == "bits", answer.message
    running.check_alive()


def test_bad_requests_and_a_stale_sequence_are_answered_and_nodes_serve_on(graph):  # noqa: F811
    running, client = graph
    from eg_ros_interfaces.srv import ComputeGains, Execute, GetLandscape, GetTransitions, Probe

    assert set_parameter(client, "empowerment", "wait_timeout", 0.5).successful
    bad = [
        ("execute", Execute.Request(step=10**12, action=1), "is ahead of the world"),
        (
            "execute",
            Execute.Request(step=0, action=9),
            "action index 9 out of range; actions are 0..4",
        ),
        ("probe", Probe.Request(step=10**12, samples=10, horizon=1), "but the world is at step"),
        (
            "gridworld/transitions",
            GetTransitions.Request(first_step=10**12, count=5),
            "beyond the",
        ),
        (
            "empowerment/compute_gains",
            ComputeGains.Request(
                criterion="eg",
                state=3,
                horizon=1,
                samples=3,
                gain_mode="predictive",
                expected_sequence=10**12,
            ),
            "still waiting after 0.5 s",
        ),
        # Work bounds: refused before anything is computed, with the bound in the message.
        (
            "empowerment/compute_gains",
            ComputeGains.Request(criterion="eg", state=3, horizon=2**31, samples=3),
            "horizon = 2147483648 must be a whole number from 1 to 22",
        ),
        (
            "empowerment/compute_gains",
            ComputeGains.Request(criterion="eg", state=3, horizon=12, samples=3),
            "horizon 12 needs 6 channel(s) of 5^12",
        ),
        (
            "model/compute_gains",
            ComputeGains.Request(
                criterion="ig", state=3, horizon=12, objective="sequence", samples=3
            ),
            "hypothetical states a request may carry",
        ),
        (
            "probe",
            Probe.Request(step=0, samples=10_000, horizon=6),
            "5^6 = 15625 candidates x 10000 try-outs x 6 steps are more than",
        ),
        (
            "empowerment/landscape",
            GetLandscape.Request(horizon=22),
            "a landscape at horizon 22 on 81 states",
        ),
    ]
    for service, request, message in bad:
        response = client.call(service, request)
        assert not response.success and message in response.message, (service, response.message)
        # Only a node that is still waiting asks to be asked again; a wrong request is refused.
        waiting = message.startswith("still waiting")
        assert response.status == (response.RETRY_LATER if waiting else response.REFUSED), service
    # The explorer may start late
    wait_for_progress(client, lambda p: p.steps_done >= 100, timeout=120)
    good = client.call("gridworld/transitions", GetTransitions.Request(first_step=0, count=3))
    assert good.success and [t.step for t in good.transitions] == [0, 1, 2]
    running.check_alive()
