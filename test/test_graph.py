"""The ROS 2 graph end to end: install layout, graph equals core, live parameters, service errors,
containment. Every graph runs as real processes on its own ROS_DOMAIN_ID, discovery on loopback
only."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402
from eg_ros.run.supervisor import Graph, executable  # noqa: E402
from eg_ros.params_files import read_params_file  # noqa: E402


def run_experiment(tmp_path: Path, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_experiment.py"), *arguments],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )


def test_install_layout_is_what_ros2_run_looks_up():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix("eg_ros"))
    for node in ("gridworld", "model", "empowerment", "explorer"):
        assert (prefix / "lib" / "eg_ros" / node).is_file()
        assert os.access(prefix / "lib" / "eg_ros" / node, os.X_OK)
    share = Path(get_package_share_directory("eg_ros"))
    assert (share / "package.xml").is_file() and (share / "rviz" / "eg_ros.rviz").is_file()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "eg_ros").is_file()
    assert Path(
        get_package_share_directory("eg_ros_interfaces"), "srv", "ComputeGains.srv"
    ).is_file()
    # Byte-compiled by the set-up: no process compiles eg_ros's modules when it starts.
    import importlib.util

    import eg_ros

    modules = list(Path(eg_ros.__file__).parent.rglob("*.py"))
    assert modules and all(Path(importlib.util.cache_from_source(m)).is_file() for m in modules)


#: (criterion, horizon, options): every criterion, and every setting the core reads, each in one
#: case at least. A case holds several settings at once, as each graph costs seconds; in each, the
#: core run without any one of them takes other actions (tested below), so a node that ignored it
#: would decide apart from the core.
GRAPH_CASES = [
    ("eg", 2, ["--batches", "3", "--noise", '{"up": 0.3, "left": 0.2}']),  # default readings
    ("eg", 1, ["--gain-mode", "predictive", "--support", "all"]),
    ("eg", 2, ["--objective", "sequence", "--update", "transition", "--noise", '{"up": 0.3}']),
    ("ig", 1, []),
    ("pe", 1, ["--noise", '{"up": 0.3}', "--update", "try_outs"]),  # the paper-literal reading
    ("novelty", 1, []),
    ("random", 1, []),
]
GRAPH_STEPS = 120


def core_actions(tmp_path: Path, criterion: str, horizon: int, options: list[str]) -> list:
    """The actions of the core run of a graph case."""
    from eg_ros.core.explorer import explore
    from eg_ros.run.plan import parse_plan

    plan = parse_plan(
        ["--world", "lava_room", "--criterion", criterion, "--horizon", str(horizon),
         "--steps", str(GRAPH_STEPS), "--seed", "4", "--out", str(tmp_path / "run"), *options]
    )  # fmt: skip
    return explore(plan.fresh_world(), plan.config, GRAPH_STEPS).actions


@pytest.mark.parametrize("criterion, horizon, options", [c for c in GRAPH_CASES if c[2]])
def test_every_option_of_a_graph_case_changes_the_cores_actions(
    tmp_path, criterion, horizon, options
):
    actions = core_actions(tmp_path, criterion, horizon, options)
    for at in range(0, len(options), 2):
        without = options[:at] + options[at + 2:]
        assert core_actions(tmp_path, criterion, horizon, without) != actions, (
            f"{options[at]} {options[at + 1]} does not change the actions: its graph case does"
            " not test that the nodes honour it"
        )


@pytest.mark.parametrize("criterion, horizon, extra", GRAPH_CASES)
def test_graph_run_equals_core_run(tmp_path, criterion, horizon, extra):
    out = tmp_path / "run"
    result = run_experiment(
        tmp_path,
        "--world",
        "lava_room",
        "--criterion",
        criterion,
        "--horizon",
        str(horizon),
        "--steps",
        str(GRAPH_STEPS),
        "--seed",
        "4",
        "--out",
        str(out),
        "--compare-core",
        "--quiet",
        *extra,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["graph_equals_core"] is True
    assert summary["steps"] == summary["model_transitions"] == GRAPH_STEPS
    latency = summary["step_ms"]
    assert 0 < latency["p50"] <= latency["p99"] <= latency["max"] < 60_000
    # Half the steps took their median or longer (to the 2.3 % of its bin), and the rates count
    # every step: the run's from the nodes' launch, the explorer's from its first step.
    least = GRAPH_STEPS / 2 * latency["p50"] / 1e3 / 1.05
    assert summary["seconds_exploring"] >= least
    assert summary["explorer_steps_per_second"] <= GRAPH_STEPS / least
    visits = np.load(out / "visits.npy")
    assert visits.sum() == GRAPH_STEPS
    transitions = np.load(out / "transitions.npy")
    assert np.array_equal(np.bincount(transitions[:, 0], minlength=len(visits)), visits)
    assert (out / "visitation.png").stat().st_size > 1000
    config = json.loads((out / "config.json").read_text())
    assert (
        config["settings"]["criterion"] == criterion
        and config["node_parameters"]["explorer"]["steps"] == GRAPH_STEPS
    )
    assert read_params_file(out / "parameters.yaml") == config["settings"]


@pytest.mark.parametrize(
    "world, options, on_a_grid",
    [
        ("gymnasium:FrozenLake-v1", '{"map_name": "8x8", "is_slippery": true}', True),
        ("gymnasium:Taxi-v4", "", False),
    ],
)
def test_a_gymnasium_world_runs_through_the_graph_as_in_the_core(
    tmp_path, world, options, on_a_grid
):
    out = tmp_path / "run"
    result = run_experiment(
        tmp_path, "--world", world, "--world-options", options, "--criterion", "eg",
        "--horizon", "2", "--steps", "150", "--seed", "3", "--out", str(out),
        "--compare-core", "--quiet",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["graph_equals_core"] is True and summary["world"] == world
    # The learning curve against the env's own table, and a heat map where the env is a grid.
    curve = summary["learning"]
    assert curve["steps"] == [10, 20, 50, 100, 150]
    assert curve["model_error"][-1] < curve["model_error"][0]
    assert 0 < curve["pair_coverage"][-1] <= curve["state_coverage"][-1] <= 1
    assert curve["empowerment_error"] >= 0 and (out / "learning.png").is_file()
    assert (out / "visitation.png").is_file() == on_a_grid


def test_a_run_is_repeated_from_its_parameter_file(tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    result = run_experiment(
        tmp_path,
        "--params-file",
        str(ROOT / "config" / "two_rooms.yaml"),
        "--steps",
        "60",
        "--seed",
        "5",
        "--out",
        str(first),
        "--quiet",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    settings = read_params_file(first / "parameters.yaml")
    assert settings["world"] == "two_rooms" and settings["steps"] == 60 and settings["seed"] == 5
    result = run_experiment(
        tmp_path, "--params-file", str(first / "parameters.yaml"), "--out", str(again), "--quiet"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert np.array_equal(np.load(first / "transitions.npy"), np.load(again / "transitions.npy"))
    assert (again / "parameters.yaml").read_text().split("\n", 2)[2] == (
        first / "parameters.yaml"
    ).read_text().split("\n", 2)[2]


def test_orchestration_refuses_bad_arguments_and_existing_folders(tmp_path, monkeypatch, capsys):
    from eg_ros.run.session import main

    monkeypatch.chdir(tmp_path)
    existing = tmp_path / "taken"
    existing.mkdir()
    float_as_int = tmp_path / "typed.yaml"
    float_as_int.write_text("model:\n  ros__parameters:\n    wait_timeout: 3\n")
    disagreeing = tmp_path / "seeds.yaml"
    disagreeing.write_text(
        "gridworld:\n  ros__parameters:\n    seed: 1\n"
        "explorer:\n  ros__parameters:\n    seed: 2\n"
    )
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("explorer:\n  ros__parameters:\n    alpha: 0.1\n")
    bad_map = tmp_path / "bad_map.yaml"
    bad_map.write_text("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n")
    (tmp_path / "map.pgm").write_bytes(b"P5\n2 2\n255\n" + bytes([254] * 4))
    cases = [
        (["--out", str(existing)], "already exists"),
        (["--world", str(bad_map)], f"map '{bad_map}' key 'mode': unknown mode 'fancy'"),
        (["--map-topic", "/map"], "--map-topic /map: a live map is for the gridworld node alone"),
        (["--criterion", "telepathy"], "unknown criterion"),
        (["--horizon", "0"], "horizon = 0"),
        (["--steps", "-3"], "steps = -3"),
        (["--world", "nowhere"], "no built-in map or file named 'nowhere'"),
        (["--horizon", "14"], "horizon 14 needs"),
        (["--domain-id", "500"], "--domain-id 500"),
        (["--remote", "navigator"], "--remote navigator: not a node of the graph"),
        (["--params-file", "missing.yaml"], "the parameter file missing.yaml cannot be read"),
        (
            ["--params-file", str(float_as_int)],
            "3 is an integer, and ROS parameters are typed; write 3.0",
        ),
        (
            ["--params-file", str(disagreeing)],
            "seed is 1 for gridworld but 2 for explorer",
        ),
        (["--params-file", str(unknown)], "'alpha' is not a parameter of explorer"),
        (["--world", "gymnasium:Nope-v0"], "NameNotFound: Environment `Nope` doesn't exist"),
        (["--world", "gymnasium:Blackjack-v1"], "must both be Discrete"),
        (
            ["--world", "gymnasium:FrozenLake-v1", "--world-options", '{"map_nam": "8x8"}'],
            "unexpected keyword argument 'map_nam'",
        ),
    ]
    for arguments, message in cases:
        assert main(arguments) == 2, arguments
        error = capsys.readouterr().err
        assert message in error, (arguments, error)
    assert list(existing.iterdir()) == [] and not (tmp_path / "results").exists()


@pytest.mark.parametrize(
    "signal_name, code, message", [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")]
)
def test_a_stopped_orchestrator_stops_every_node_and_says_so(tmp_path, signal_name, code, message):
    """Ctrl-C or SIGTERM mid-run: the script stops its nodes, says so in one line (no traceback)
    and exits with 128 + the signal's number."""
    import signal

    process, children = start_endless_run(tmp_path)
    process.send_signal(getattr(signal, signal_name))
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert f"{message}: every node was stopped" in stderr and "Traceback" not in stderr, stderr
    assert not [pid for pid in children if Path(f"/proc/{pid}").exists()], "nodes left running"


def test_nodes_do_not_outlive_a_killed_orchestrator(tmp_path):
    """SIGKILL the orchestration script mid-run: every node it started must exit by itself."""
    import signal

    process, children = start_endless_run(tmp_path)
    process.send_signal(signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 20
    alive = children
    while alive and time.monotonic() < deadline:
        time.sleep(0.5)
        alive = [
            pid
            for pid in children
            if Path(f"/proc/{pid}").exists()
            and "Z" not in Path(f"/proc/{pid}/stat").read_text().split()[2]
        ]
    assert not alive, f"nodes left running: {alive}"


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """A running graph, a long run, and an rclpy node to talk to it, on a domain of its own."""
    folder = tmp_path_factory.mktemp("graph")
    (folder / "logs").mkdir()
    domain, lock = claim_domain_id(None)
    env = node_environment(domain)
    os.environ.update({
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": env["ROS_AUTOMATIC_DISCOVERY_RANGE"],
    })
    running = Graph(folder, env)
    for node, parameters in [
        ("gridworld", {"world": "open_room"}),
        ("model", {}),
        ("empowerment", {}),
        ("explorer", {"criterion": "eg", "horizon": 1, "steps": 10_000_000}),
    ]:
        running.start(node, parameters)
    rclpy.init()
    from eg_ros.run.graph_client import GraphClient

    client = GraphClient("test_client")
    client.wait_ready(
        ["execute", "probe", "model/compute_gains", "empowerment/compute_gains"],
        60,
        running.check_alive,
    )
    # The explorer checks a parameter against its world: once it explores, it knows it.
    wait_for_progress(client, lambda progress: progress.steps_done > 0, timeout=120)
    yield running, client
    client.destroy_node()
    rclpy.try_shutdown()
    running.stop()
    lock.close()


def set_parameter(client, node: str, name: str, value):
    return client.set_parameter(node, name, value)


def wait_for_progress(client, predicate, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(client, timeout_sec=0.2)
        if client.progress is not None and predicate(client.progress):
            return client.progress
    raise AssertionError(
        f"no progress message satisfied the condition in {timeout} s: {client.progress}"
    )


def test_explorer_rejects_bad_parameters_and_swaps_criterion_live(graph):
    running, client = graph
    first = wait_for_progress(client, lambda p: p.steps_done >= 100)
    for name, value, reason in [
        ("criterion", "telepathy", "unknown criterion 'telepathy'"),
        ("horizon", 0, "horizon = 0"),
        ("horizon", 14, "horizon 14 needs"),
        ("objective", "plan", "unknown objective 'plan'"),
        ("resend_after", 0.0, "resend_after = 0.0 must be a number > 0"),
    ]:
        result = set_parameter(client, "explorer", name, value)
        assert not result.successful and reason in result.reason
    assert (
        wait_for_progress(client, lambda p: p.steps_done > first.steps_done + 100).criterion
        == "eg"
    )
    assert set_parameter(client, "explorer", "criterion", "ig").successful
    swapped = wait_for_progress(client, lambda p: p.criterion == "ig")
    assert swapped.horizon == 1
    assert set_parameter(client, "explorer", "horizon", 2).successful
    assert wait_for_progress(client, lambda p: p.horizon == 2).criterion == "ig"
    running.check_alive()


def test_services_refuse_bad_requests_and_keep_serving(graph):
    running, client = graph
    from eg_ros_interfaces.srv import ComputeGains

    bad = [
        (
            "empowerment/compute_gains",
            ComputeGains.Request(criterion="eg", state=999, horizon=1),
            "state 999 out of range",
        ),
        (
            "empowerment/compute_gains",
            ComputeGains.Request(criterion="eg", state=0, horizon=0),
            "horizon = 0",
        ),
        (
            "empowerment/compute_gains",
            ComputeGains.Request(criterion="ig", state=0, horizon=1),
            "is not served by",
        ),
        (
            "model/compute_gains",
            ComputeGains.Request(criterion="ig", state=0, horizon=1, gain_mode="psychic"),
            "unknown gain_mode",
        ),
        (
            "model/compute_gains",
            ComputeGains.Request(criterion="eg", state=0, horizon=1),
            "is not served by",
        ),
        # Both servers read a request alike (eg_ros.nodes.samples): a horizon is never defaulted.
        (
            "model/compute_gains",
            ComputeGains.Request(criterion="ig", state=0, horizon=0),
            "horizon = 0",
        ),
    ]
    for service, request, message in bad:
        response = client.call(service, request)
        assert not response.success and message in response.message, (service, response.message)
    good = client.call(
        "model/compute_gains",
        ComputeGains.Request(
            criterion="novelty", state=0, horizon=1, gain_mode="predictive", samples=3
        ),
    )
    assert good.success and len(good.gains) == 5
    good = client.call(
        "empowerment/compute_gains",
        ComputeGains.Request(
            criterion="eg", state=5, horizon=1, gain_mode="predictive", samples=3
        ),
    )
    assert good.success and len(good.gains) == 5 and good.units == "nats"
    # The EG decomposition of eqs. (11)-(12) per candidate: novelty, and a source-weighted KL
    # (never < 0).
    assert len(good.novelty) == len(good.progress) == 5 and min(good.progress) >= -1e-12
    running.check_alive()


def test_every_executed_step_is_published_as_a_transition_and_then_as_the_state_it_led_to(graph):
    # The gridworld publishes each executed step's transition and then its state: no transition
    # lost (the stream keeps all), none reordered. The state is latched (depth 1, for late
    # joiners): a reader that falls behind under load gets the newest, so states may be skipped.
    running, client = graph
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from eg_ros_interfaces.msg import State, Transition

    every = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    states, transitions = [], []
    subscriptions = [
        client.create_subscription(State, "state", states.append, every),
        client.create_subscription(Transition, "transition", transitions.append, every),
    ]
    deadline = time.monotonic() + 30
    while len(transitions) < 300 and time.monotonic() < deadline:
        rclpy.spin_once(client, timeout_sec=0.1)
    for subscription in subscriptions:
        client.destroy_subscription(subscription)
    assert len(transitions) >= 300, len(transitions)
    state_at = {int(msg.step): msg for msg in states}
    steps = [int(msg.step) for msg in states]
    assert steps == sorted(state_at) and len(states) == len(steps)  # in order, each once
    first = int(transitions[0].step)
    assert [int(t.step) for t in transitions] == list(range(first, first + len(transitions)))
    compared = [t for t in transitions if int(t.step) + 1 in state_at]
    assert len(compared) >= 100, len(compared)
    for transition in compared:
        state = state_at[int(transition.step) + 1]
        assert state.state == transition.next_state and not state.reset, (transition, state)
        assert state.header.stamp == transition.header.stamp and state.header.frame_id == "map"
    running.check_alive()


def test_every_node_process_stays_on_loopback_and_its_own_domain(graph):
    running, _ = graph
    domains = set()
    for node, process in running.processes.items():
        environ = dict(
            entry.split("=", 1)
            for entry in Path(f"/proc/{process.pid}/environ").read_bytes().decode().split("\0")
            if "=" in entry
        )
        assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == os.environ.get(
            "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"
        )
        domains.add(environ["ROS_DOMAIN_ID"])
    assert domains == {os.environ["ROS_DOMAIN_ID"]}
    assert executable("explorer").name == "explorer"


def start_endless_run(tmp_path: Path) -> tuple[subprocess.Popen, list[str]]:
    """The orchestration script on a run that will not end by itself, once its four nodes are up;
    the script's process (text pipes) and the pids of its nodes."""
    out = tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_experiment.py"),
            "--world",
            "open_room",
            "--criterion",
            "random",
            "--steps",
            "10000000",
            "--out",
            str(out),
            "--quiet",
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while not (out / "logs" / "explorer.log").exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(3)
    children = subprocess.run(
        ["pgrep", "-P", str(process.pid)], capture_output=True, text=True
    ).stdout.split()
    assert len(children) == 4
    return process, children


def test_a_finished_run_on_a_large_map_keeps_its_summary_and_every_measure(tmp_path):
    # 40 x 40 cells of 0.5 m (10 free pixels of 0.05 m a side): a map_server map of 1,600 free
    # cells, explored at T = 2, whose learning curve ends with the learnt E^2 landscape.
    (tmp_path / "map.pgm").write_bytes(b"P5\n400 400\n255\n" + bytes([254]) * 400 * 400)
    (tmp_path / "map.yaml").write_text(
        "image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    out = tmp_path / "run"
    result = run_experiment(
        tmp_path, "--world", str(tmp_path / "map.yaml"), "--cell-size", "0.5",
        "--horizon", "2", "--steps", "150", "--seed", "1", "--out", str(out), "--quiet",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_states"] == 1600 and summary["steps"] == 150
    written = {"bag": "written", "learning": "written", "visitation": "written"}
    assert summary["measures"] == written
    assert summary["learning"]["empowerment_error"] >= 0
    assert not any(key.startswith("_") for key in summary)
