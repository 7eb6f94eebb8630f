"""Steering a running exploration the ROS way, in process on a private rclpy Context: the
``explore`` action (a goal, its feedback and result, cancel, preemption, bad goals), pause and
resume on ``explore/resume``, ``explore/status`` in order, and ``explore/markers`` in the map
frame. Stopping and going on loses and changes nothing: two goals decide as one uninterrupted core
run of the same steps."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from eg_ros.core.explorer import ExplorerConfig, explore  # noqa: E402
from eg_ros.core.world import GridWorld  # noqa: E402
from eg_ros.nodes.empowerment_node import EmpowermentNode  # noqa: E402
from eg_ros.nodes.explorer_node import ExplorerNode  # noqa: E402
from eg_ros.nodes.gridworld_node import GridworldNode  # noqa: E402
from eg_ros.nodes.model_node import ModelNode  # noqa: E402
from eg_ros.nodes.qos import LATCHED_QOS, STATUS_COURSE_QOS, STATUS_QOS  # noqa: E402
from eg_ros.run.domains import claim_domain_id  # noqa: E402
from eg_ros_interfaces.action import Explore  # noqa: E402

#: Fast decisions, the same as the core's below.
SETTINGS = {"horizon": 1, "seed": 4}


class Graph:
    """The four nodes, each executor in a thread of its own (the explorer's runs its loop), and a
    client node the test spins."""

    def __init__(self, context, **explorer_parameters) -> None:
        self.context = context
        overrides = [
            Parameter(name, value=value)
            for name, value in {"steps": 0, **SETTINGS, **explorer_parameters}.items()
        ]
        seed = [Parameter("seed", value=SETTINGS["seed"])]
        self.gridworld = GridworldNode(context=context, parameter_overrides=seed)
        self.servers = [
            self.gridworld, ModelNode(context=context), EmpowermentNode(context=context)
        ]
        self.explorer = ExplorerNode(context=context, parameter_overrides=overrides)
        self.client = rclpy.create_node("steering_client", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.client)
        self.status: list[str] = []
        self.markers: list[MarkerArray] = []
        self.client.create_subscription(
            String, "explore/status", lambda m: self.status.append(m.data), STATUS_COURSE_QOS
        )
        self.client.create_subscription(
            MarkerArray, "explore/markers", self.markers.append, LATCHED_QOS
        )
        self.resume = self.client.create_publisher(Bool, "explore/resume", 10)
        self.action = ActionClient(self.client, Explore, "explore")
        self._stop = False
        self.failure: Exception | None = None
        serve = SingleThreadedExecutor(context=context)
        for node in self.servers:
            serve.add_node(node)
        self.threads = [threading.Thread(target=self._serve, args=(serve,), daemon=True)]
        drive = SingleThreadedExecutor(context=context)
        drive.add_node(self.explorer)
        self.threads.append(threading.Thread(target=self._drive, args=(drive,), daemon=True))
        for thread in self.threads:
            thread.start()

    def ready(self) -> None:
        """Wait for the action and the explorer's first status (inside the fixture's cleanup: a
        graph left running would spin on into the next tests of this process)."""
        if not self.action.wait_for_server(timeout_sec=60):
            # What the client's graph holds, for a failure that has not been reproduced yet.
            action = "explore/_action/"
            servers = {
                name: (self.client.count_services(action + name), self.client.count_clients(
                    action + name))
                for name in ("send_goal", "cancel_goal", "get_result")
            }
            topics = {
                name: (self.client.count_publishers(action + name), self.client.count_subscribers(
                    action + name))
                for name in ("status", "feedback")
            }
            raise AssertionError(
                f"no explore action after 60 s: (servers, clients) {servers}, (publishers,"
                f" subscribers) {topics}, explorer failure {self.failure!r}"
            )
        self.until(lambda: "idle" in self.status, "the explorer's first status")

    def _serve(self, executor) -> None:
        try:
            while not self._stop and self.context.ok():
                executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 (the context shut down under the spin: the end)
            if self.context.ok():
                raise

    def _drive(self, executor) -> None:
        try:
            self.explorer.drive(executor)
        except SystemExit:
            pass
        except Exception as error:  # noqa: BLE001 (kept for the test to report)
            if self.context.ok():
                self.failure = error

    def until(self, condition, what: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            assert self.failure is None, f"the explorer failed: {self.failure!r}"
            assert time.monotonic() < deadline, f"timed out waiting for {what}: {self.status}"
            self.executor.spin_once(timeout_sec=0.05)

    def wait(self, future, timeout: float = 120.0):
        self.until(future.done, "an answer", timeout)
        return future.result()

    def send(self, steps: int, criterion: str = "", feedback=None):
        """A goal's handle (accepted or not)."""
        goal = Explore.Goal(steps=steps, criterion=criterion)
        return self.wait(self.action.send_goal_async(goal, feedback_callback=feedback))

    @property
    def step(self) -> int:
        return self.gridworld.world.step_count

    def history(self) -> list[tuple[int, int]]:
        """(state, action) of every executed step."""
        return [(t.state, t.action) for t in self.gridworld.history[: self.step]]

    def stop(self) -> None:
        """Stop serving and destroy every node: a transient-local writer left alive would serve
        the next test's readers on a reused domain."""
        self._stop = True
        self.action.destroy()  # (destroy_node leaves it on the graph)
        for node in (*self.servers, self.explorer, self.client):
            node.destroy_node()


@pytest.fixture
def graph(request):
    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    running = Graph(context, **getattr(request, "param", {}))
    try:
        running.ready()
        yield running
    finally:
        rclpy.shutdown(context=context)
        for thread in running.threads:
            thread.join(timeout=10)
        running.stop()
        lock.close()


def core_history(steps: int) -> list[tuple[int, int]]:
    world = GridWorld.from_preset("open_room", seed=SETTINGS["seed"])
    result = explore(world, ExplorerConfig(**SETTINGS), steps)
    return list(zip(result.states, result.actions))


@pytest.mark.parametrize("graph", [{"progress_every": 40}], indirect=True)
def test_a_goal_gives_feedback_then_its_result(graph):
    feedback = []
    handle = graph.send(120, feedback=lambda m: feedback.append(m.feedback))
    assert handle.accepted
    result = graph.wait(handle.get_result_async()).result
    assert result.status == Explore.Result.SUCCEEDED and result.steps_done == 120
    assert 0 < result.coverage <= 1 and result.message == "120 steps explored"
    graph.until(lambda: len(feedback) == 3, "the feedback of every 40 steps")
    assert [f.steps_done for f in feedback] == [40, 80, 120]
    assert [f.step for f in feedback] == [40, 80, 120]
    last = feedback[-1]
    assert last.criterion == "eg" and len(last.gains) == 5 and list(last.actions) == [
        last.candidate
    ]
    assert graph.step == 120


def test_cancel_then_a_new_goal_loses_and_changes_nothing(graph):
    first = graph.send(0)  # until cancelled
    graph.until(lambda: graph.step >= 60, "60 steps")
    graph.wait(first.cancel_goal_async())
    cancelled = graph.wait(first.get_result_async()).result
    assert cancelled.status == Explore.Result.CANCELED and cancelled.steps_done >= 60
    stopped = graph.step
    assert cancelled.steps_done == stopped
    time.sleep(0.5)
    assert graph.step == stopped  # nothing runs between goals
    total = stopped + 90
    second = graph.send(90)
    done = graph.wait(second.get_result_async()).result
    assert done.status == Explore.Result.SUCCEEDED and graph.step == total
    # The two goals together decide as one uninterrupted run of the core.
    assert graph.history() == core_history(total)


def test_pause_and_resume_and_the_status_in_order(graph):
    goal = graph.send(0)
    graph.until(lambda: graph.step >= 20, "20 steps")
    graph.resume.publish(Bool(data=False))
    graph.until(lambda: "exploration_paused" in graph.status, "the pause")
    paused_at = graph.step
    time.sleep(1.0)
    assert graph.step <= paused_at + 1  # at most the step under way when the pause came
    held = graph.step
    graph.resume.publish(Bool(data=True))
    graph.until(lambda: graph.step >= held + 20, "20 more steps")
    graph.wait(goal.cancel_goal_async())
    graph.wait(goal.get_result_async())
    graph.until(lambda: graph.status[-1] == "idle", "idle")
    last = graph.send(10)
    assert graph.wait(last.get_result_async()).result.status == Explore.Result.SUCCEEDED
    graph.until(lambda: graph.status[-1] == "exploration_complete", "the end")
    assert graph.status == [
        "idle",
        "exploration_started",
        "exploration_paused",
        "exploration_resumed",
        "idle",
        "exploration_started",
        "exploration_complete",
    ]
    # A reader that joins now (`ros2 topic echo --once`) gets the current status, not a past one.
    late: list[str] = []
    graph.client.create_subscription(
        String, "explore/status", lambda m: late.append(m.data), STATUS_QOS
    )
    graph.until(lambda: late, "a late reader's first status")
    assert late == ["exploration_complete"]


def test_markers_show_the_agent_and_its_candidates_in_the_map_frame(graph):
    graph.wait(graph.send(30).get_result_async())
    graph.until(
        lambda: any(any(m.ns == "candidates" for m in a.markers) for a in graph.markers),
        "the decision markers",
    )
    markers = [m for a in graph.markers for m in a.markers if m.ns in ("agent", "candidates")]
    assert {m.ns for m in markers} == {"agent", "candidates"}
    assert all(m.header.frame_id == "map" for m in markers)
    cell = graph.explorer.shape.grid.cells[graph.explorer.decision.state]
    agent = next(m for m in markers if m.ns == "agent")
    grid = graph.explorer.shape.grid
    centre = grid.origin[0] + (cell[0] + 0.5) * grid.resolution
    assert agent.pose.position.x == pytest.approx(centre)


def test_bad_goals_are_rejected_with_the_reason_and_the_run_goes_on(graph):
    assert not graph.send(10, criterion="telepathy").accepted
    graph.until(lambda: graph.status[-1].startswith("goal rejected"), "the reason")
    assert "unknown criterion 'telepathy'" in graph.status[-1]
    graph.wait(graph.send(5).get_result_async())
    assert not graph.send(2**64 - 1).accepted
    graph.until(lambda: "would take the world past step" in graph.status[-1], "the reason")
    # Unharmed: the next goal runs, with the criterion it names.
    result = graph.wait(graph.send(15, criterion="ig").get_result_async()).result
    assert result.status == Explore.Result.SUCCEEDED and graph.step == 20
    assert graph.explorer.values["criterion"] == "ig"


def test_a_newer_goal_preempts_the_running_one(graph):
    first = graph.send(0)
    graph.until(lambda: graph.step >= 10, "10 steps")
    second = graph.send(25)
    preempted = graph.wait(first.get_result_async()).result
    assert preempted.status == Explore.Result.CANCELED
    assert preempted.message == "preempted by a newer goal"
    start = preempted.steps_done
    done = graph.wait(second.get_result_async()).result
    assert done.status == Explore.Result.SUCCEEDED and graph.step == start + 25
    assert graph.history() == core_history(graph.step)
    assert np.all(graph.explorer.visits >= 0)


def test_a_destroyed_explorer_leaves_no_action_on_the_graph():
    # rclpy's destroy_node leaves action servers alive: the next graph on the domain met a ghost.
    domain, lock = claim_domain_id(None)
    contexts = [rclpy.Context(), rclpy.Context()]
    try:
        rclpy.init(context=contexts[0], domain_id=domain)
        rclpy.init(context=contexts[1], domain_id=domain)
        explorer = ExplorerNode(context=contexts[0])
        explorer.start(GridWorld.from_preset("open_room").shape)
        looker = rclpy.create_node("looker", context=contexts[1])
        goals = "explore/_action/send_goal"
        deadline = time.monotonic() + 30
        while looker.count_services(goals) == 0:
            assert time.monotonic() < deadline, "the explorer's action never appeared"
            time.sleep(0.05)
        explorer.destroy_node()
        deadline = time.monotonic() + 30
        while looker.count_services(goals) or looker.count_publishers("explore/_action/status"):
            assert time.monotonic() < deadline, "the destroyed explorer's action stayed"
            time.sleep(0.05)
        looker.destroy_node()
    finally:
        for context in contexts:
            rclpy.try_shutdown(context=context)
        lock.close()
