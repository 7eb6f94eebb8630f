"""A clean start: logs a user can follow while a node runs, and a gains request that comes before
the empowerment node's first snapshot waits for it, or says truthfully that none came; a run script
takes over the domain its parent claimed for it. Real processes, each test on a domain of its own,
loopback only."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time

import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from eg_ros.run.domains import claim_domain_id, handing_over, node_environment  # noqa: E402
from eg_ros.run.supervisor import BESIDE_CHAIN_NICE, Graph, beside_chain  # noqa: E402
from rclpy.task import Future  # noqa: E402


def test_the_nodes_beside_a_step_chain_are_those_that_serve_no_gains_and_the_explorer():
    assert beside_chain("empowerment") == {"model", "explorer"}
    assert beside_chain("model") == {"empowerment", "explorer"}
    # The explorer computes novelty's and random's gains itself: it is in the chain.
    assert beside_chain(None) == {"model", "empowerment"}


@pytest.mark.skipif(
    not os.path.exists("/proc/self/autogroup"), reason="the kernel groups no processes by session"
)
def test_a_node_beside_the_chain_runs_with_the_smaller_share_once_the_graph_serves(tmp_path):
    (tmp_path / "logs").mkdir()
    domain, lock = claim_domain_id(None)
    graph = Graph(
        tmp_path, node_environment(domain), respawn=False, beside_chain=frozenset({"model"})
    )
    try:
        graph.start("gridworld", {"world": "open_room"})
        graph.start("model", {})

        def nice() -> dict[str, int]:
            return {
                node: int(open(f"/proc/{process.pid}/autogroup").read().split("nice")[1])
                for node, process in graph.processes.items()
            }

        assert nice() == {"gridworld": 0, "model": 0}  # at start-up every node is in the chain
        graph.lower_shares()
        assert nice() == {"gridworld": 0, "model": BESIDE_CHAIN_NICE}
        graph.processes["model"].kill()
        graph.processes["model"].wait()
        graph.start("model", {})  # as a respawn: into the running graph
        assert nice() == {"gridworld": 0, "model": BESIDE_CHAIN_NICE}
    finally:
        graph.stop()
        lock.close()


def test_a_node_log_shows_its_lines_while_the_node_runs(tmp_path, monkeypatch):
    # rcutils on stdout, which the C library buffers by the block when it is a file: the setting
    # must win.
    monkeypatch.setenv("RCUTILS_LOGGING_USE_STDOUT", "1")
    (tmp_path / "logs").mkdir()
    domain, lock = claim_domain_id(None)
    graph = Graph(tmp_path, node_environment(domain), respawn=False)
    try:
        graph.start("gridworld", {"world": "open_room"})
        log, deadline = tmp_path / "logs" / "gridworld.log", time.monotonic() + 60
        while "agent at state" not in log.read_text():
            assert graph.processes["gridworld"].poll() is None, log.read_text()
            assert time.monotonic() < deadline, f"no line in {log} after 60 s: {log.read_text()!r}"
            time.sleep(0.1)
        assert graph.processes["gridworld"].poll() is None  # the line came while the node runs
    finally:
        graph.stop()
        lock.close()


@contextlib.contextmanager
def graph_and_client(tmp_path, name: str):
    """(Graph, GraphClient) on a domain of their own, the client on rclpy's default context; every
    node stopped after."""
    from eg_ros.run.graph_client import GraphClient

    (tmp_path / "logs").mkdir()
    domain, lock = claim_domain_id(None)
    graph = Graph(tmp_path, node_environment(domain), respawn=False)
    rclpy.init(domain_id=domain)
    client = None
    try:
        client = GraphClient(name)
        yield graph, client
    finally:
        if client is not None:
            client.destroy_node()
        rclpy.try_shutdown()
        graph.stop()
        lock.close()


@pytest.mark.default_context
def test_waiting_for_services_returns_once_all_are_served_and_names_those_that_are_not(tmp_path):
    with graph_and_client(tmp_path, "ready_client") as (graph, client):
        graph.start("gridworld", {"world": "open_room"})
        client.wait_ready(["execute", "probe", "gridworld/transitions"], 60, graph.check_alive)
        with pytest.raises(TimeoutError) as refused:
            client.wait_ready(["execute", "model/snapshot"], 0.5, graph.check_alive)
        assert str(refused.value) == "service(s) 'model/snapshot' did not appear within 0.5 s"


@pytest.mark.default_context
def test_a_gains_request_before_the_first_snapshot_waits_for_it_and_says_so_truthfully(tmp_path):
    from eg_ros_interfaces.srv import ComputeGains

    request = ComputeGains.Request(
        criterion="eg", state=3, horizon=1, gain_mode="predictive", samples=3
    )
    with graph_and_client(tmp_path, "start_client") as (graph, client):
        graph.start("gridworld", {"world": "open_room"})  # the map the others learn
        graph.start("empowerment", {"wait_timeout": 1.0})
        client.wait_ready(["empowerment/compute_gains"], 60, graph.check_alive)
        # Made now and used after the next call (over a second): discovery has settled both ways by
        # then.
        gains_client = client.create_client(ComputeGains, "empowerment/compute_gains")
        # No model anywhere: the request waits its wait_timeout for a snapshot, then says that none
        # came.
        started = time.monotonic()
        refused = client.call("empowerment/compute_gains", request)
        assert (
            not refused.success and "no snapshot of the model after 1.0 s" in refused.message
        ), refused.message
        assert 1.0 <= time.monotonic() - started < 5.0
        # A request sent before the model exists waits for the first snapshot instead of being
        # refused.
        assert client.set_parameter("empowerment", "wait_timeout", 60.0).successful
        assert gains_client.wait_for_service(timeout_sec=10)
        future = gains_client.call_async(request)
        rclpy.spin_until_future_complete(client, future, timeout_sec=1.0)
        assert not future.done()  # waiting: no model yet
        graph.start("model", {})
        started = time.monotonic()
        rclpy.spin_until_future_complete(client, future, timeout_sec=60.0)
        assert future.done() and future.result().success, future.result()
        assert len(future.result().gains) == 5 and time.monotonic() - started < 30.0
        graph.check_alive()


CLAIM = (
    "import sys; from eg_ros.run.domains import claim_domain_id;"
    " claim_domain_id(int(sys.argv[1]))"
)


def test_a_run_script_takes_over_the_domain_its_parent_holds_and_no_other_process_can():
    domain, lock = claim_domain_id(None)
    with lock:
        handed = subprocess.run(
            [sys.executable, "-c", CLAIM, str(domain)],
            env={**os.environ, **handing_over(domain, lock)},
            pass_fds=(lock.fileno(),),
            capture_output=True,
            text=True,
            timeout=60,
        )
        other = subprocess.run(
            [sys.executable, "-c", CLAIM, str(domain)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert handed.returncode == 0, handed.stderr
    assert other.returncode != 0 and f"ROS_DOMAIN_ID {domain} is in use" in other.stderr


def test_a_process_never_claims_the_domain_it_released_last_while_others_are_free():
    # What is left of a graph (a participant not yet freed) stays on its domain for a while.
    claimed = []
    for _ in range(3):
        domain, lock = claim_domain_id(None)
        claimed.append(domain)
        lock.close()
    assert len(set(claimed)) == 3, claimed


class AnswersTheSecondGoal:
    """An action client whose first goal's answer is lost, as when the server has not yet matched
    the client's reader."""

    def __init__(self) -> None:
        self.sent = []

    def wait_for_server(self, timeout_sec: float) -> bool:
        return timeout_sec > 0

    def send_goal_async(self, goal, feedback_callback=None):
        future = Future()
        self.sent.append(goal)
        if len(self.sent) > 1:
            future.set_result(f"handle of send {len(self.sent)}")
        return future


@pytest.mark.default_context
def test_a_goal_whose_answer_is_lost_is_sent_again_and_one_never_answered_times_out():
    from eg_ros.run.graph_client import GOAL_RESEND_AFTER, GraphClient

    rclpy.init()
    client = GraphClient("goal_client")
    try:
        action = AnswersTheSecondGoal()
        started = time.monotonic()
        assert client.send_goal(action, "goal") == "handle of send 2"
        assert action.sent == ["goal", "goal"]
        assert time.monotonic() - started >= GOAL_RESEND_AFTER
        silent = AnswersTheSecondGoal()
        silent.send_goal_async = lambda goal, feedback_callback=None: Future()
        with pytest.raises(TimeoutError, match=r"not answered within 0.5 s \(1 sends\)"):
            client.send_goal(silent, "goal", timeout=0.5)
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


def test_an_explorer_takes_the_gridworlds_state_from_its_reader_when_the_executor_never_delivers(
    ros_context,
):
    # rclpy's EventsExecutor takes a sample only on the middleware's new-message event: a waiting
    # explorer looks into its reader itself. Here the executor serves another node only, so no
    # event of the explorer's reaches it at all.
    from rclpy.executors import SingleThreadedExecutor

    from eg_ros.core.world import GridWorld
    from eg_ros.nodes.explorer_node import ExplorerNode
    from eg_ros.nodes.qos import LATCHED_QOS
    from eg_ros_interfaces.msg import State

    context = ros_context
    explorer = ExplorerNode(context=context)
    explorer.start(GridWorld.from_preset("open_room").shape)
    gridworld = rclpy.create_node("gridworld", context=context)
    publisher = gridworld.create_publisher(State, "state", LATCHED_QOS)
    publisher.publish(State(step=7, state=12))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(gridworld)
    explorer.executor_ = executor
    states = []
    # In a thread, so that a wait for ever fails the test instead of hanging it.
    waiting = threading.Thread(
        target=lambda: states.append(explorer.await_first_state(look_every=0.5)), daemon=True
    )
    waiting.start()
    waiting.join(timeout=10)
    assert states, "no state in 10 s though the gridworld's sits in the explorer's reader"
    assert (states[0].step, states[0].state) == (7, 12)


def test_a_node_waiting_for_its_world_takes_it_from_the_reader_when_the_executor_never_delivers(
    ros_context,
):
    # The same for the world every node but the gridworld waits for: the reminder, due every
    # REMIND_EVERY s, is called here by hand on a node that no executor serves.
    from eg_ros.nodes.maps import when_map_arrives
    from eg_ros.nodes.qos import LATCHED_QOS
    from eg_ros_interfaces.msg import WorldInfo

    context = ros_context
    waiting = rclpy.create_node("model", context=context)
    started = []
    when_map_arrives(waiting, "world", "the gridworld's world", started.append, WorldInfo)
    gridworld = rclpy.create_node("gridworld", context=context)
    gridworld.create_publisher(WorldInfo, "world", LATCHED_QOS).publish(
        WorldInfo(n_states=81)
    )
    (reminder,) = waiting.timers
    deadline = time.monotonic() + 10
    while not started and time.monotonic() < deadline:
        time.sleep(0.1)  # the sample reaches the reader
        reminder.callback()
    assert [msg.n_states for msg in started] == [81]
    assert reminder.is_canceled()


def test_an_explorer_without_the_gridworlds_state_ends_naming_what_it_knows(ros_context):
    # A gap in the process's discovery is not mended by waiting: ending lets the respawned
    # process discover the graph afresh.
    from rclpy.executors import SingleThreadedExecutor

    from eg_ros.core.world import GridWorld
    from eg_ros.nodes.explorer_node import ExplorerNode, Undiscovered

    context = ros_context
    explorer = ExplorerNode(context=context)
    explorer.start(GridWorld.from_preset("open_room").shape)
    explorer.executor_ = SingleThreadedExecutor(context=context)
    explorer.executor_.add_node(explorer)
    with pytest.raises(Undiscovered) as refused:
        explorer.await_first_state(look_every=0.2, give_up_after=0.5)
    assert str(refused.value) == (
        "no state from the gridworld on /state 0.5 s after its world came (0 publisher(s)"
        " of it, 0 of /execute known): ending, so that a new process discovers it"
    )


class Ended:
    """A node's process that ended with ``returncode`` (None: still running)."""

    def __init__(self, returncode: int | None) -> None:
        self.returncode, self.pid = returncode, 0

    def poll(self) -> int | None:
        return self.returncode


def test_a_node_ended_undiscovered_is_restarted_on_a_budget_its_deaths_cannot_spend(
    tmp_path, monkeypatch, capsys
):
    from eg_ros.exit_codes import UNDISCOVERED
    from eg_ros.run.errors import ExperimentError
    from eg_ros.run.supervisor import MAX_RESPAWNS, MAX_RESTARTS

    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "explorer.log").write_text("no state from the gridworld\n")
    graph = Graph(tmp_path, {})
    graph.parameters["explorer"] = {}
    monkeypatch.setattr(
        Graph, "start", lambda self, node, parameters: self.processes.update({node: Ended(None)})
    )
    for _ in range(MAX_RESPAWNS):
        graph.processes["explorer"] = Ended(-9)
        graph.check_alive()
    for _ in range(MAX_RESTARTS):
        graph.processes["explorer"] = Ended(UNDISCOVERED)
        graph.check_alive()
    assert (graph.respawns, graph.restarts) == ({"explorer": 3}, {"explorer": 3})
    said = capsys.readouterr().err
    assert "node 'explorer' died with exit code -9; respawning it (3 of at most 3)" in said
    assert (
        f"node 'explorer' ended undiscovered (exit code {UNDISCOVERED}); restarting it"
        " (3 of at most 3); its last log lines:\nno state from the gridworld"
    ) in said
    graph.processes["explorer"] = Ended(UNDISCOVERED)
    with pytest.raises(ExperimentError, match="exit code 75; respawned 3 times already"):
        graph.check_alive()
