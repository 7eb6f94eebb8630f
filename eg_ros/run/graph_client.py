"""A script-style client of a running graph (as in nav2_simple_commander): blocking waits happen
here, in a script, never inside a node's callbacks."""

from __future__ import annotations

import math
import time
from typing import Callable, Iterable

import numpy as np
import rclpy
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.client import Client
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from eg_ros.core.work_bounds import MAX_TRANSITIONS_PER_ANSWER
from eg_ros.nodes.calls import call_until_answered, CallTimes
from eg_ros.nodes.goals import PAUSED
from eg_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS, STATUS_QOS
from eg_ros_interfaces.msg import Progress
from rcl_interfaces.srv import GetParameters, SetParameters
from std_msgs.msg import String
from eg_ros_interfaces.srv import (
    ComputeGains,
    Execute,
    GetLandscape,
    GetSnapshot,
    GetTransitions,
    Probe,
)

SERVICE_TYPES = {
    "execute": Execute,
    "probe": Probe,
    "model/compute_gains": ComputeGains,
    "empowerment/compute_gains": ComputeGains,
    "model/snapshot": GetSnapshot,
    "gridworld/transitions": GetTransitions,
    "empowerment/landscape": GetLandscape,
}


def service_type(name: str):
    """The type of one of the graph's services, or of a node's ``<node>/set_parameters``."""
    return SetParameters if name.endswith("/set_parameters") else SERVICE_TYPES[name]


#: Seconds without an answer before a request is sent again: far above a healthy round trip
#: (milliseconds), so a resend means a lost answer, and short enough that a lost answer costs a
#: pause, not a hang.
RESEND_AFTER = 1.0
#: Seconds without an answer to a goal before it is sent again: a resend preempts the goal's
#: first copy if that one did arrive, so this waits longer than RESEND_AFTER.
GOAL_RESEND_AFTER = 2.0
#: Seconds between two looks at whether the services a run waits for are discovered.
READY_POLL = 0.02


class StalledError(TimeoutError):
    """The explorer made no progress for longer than the run allows, though no node died."""


class Recovery:
    """Calls ``recover`` each time ``after`` s more pass without progress: the one timer of the
    run's three waits (wait_ready, follow, snapshot)."""

    def __init__(self, recover: Callable[[], None], after: float) -> None:
        self.recover, self.after = recover, after
        self.since = time.monotonic()

    def progressed(self) -> None:
        self.since = time.monotonic()

    def tick(self) -> None:
        if time.monotonic() - self.since > self.after:
            self.recover()
            self.since = time.monotonic()


def unreachable(
    nodes: Iterable[str], timeout: float, check_alive: Callable[[], None] = lambda: None
) -> list[str]:
    """The nodes among ``nodes`` whose parameter service gave no answer within ``timeout`` s to a
    participant that joins the graph now: a frozen node, or one that new processes do not
    discover. A newcomer asks because the hang it finds is of newcomers: respawned nodes that
    waited for ever on a node the older processes still reached."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("eg_ros_reachability", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    clients = {
        name: node.create_client(GetParameters, f"/{name}/get_parameters", qos_profile=SERVICE_QOS)
        for name in nodes
    }
    futures: dict[str, list] = {name: [] for name in clients}
    last_sent: dict[str, float] = {}
    answered: set[str] = set()
    deadline = time.monotonic() + timeout
    try:
        while len(answered) < len(clients) and time.monotonic() < deadline:
            check_alive()
            for name, client in clients.items():
                if any(future.done() for future in futures[name]):
                    answered.add(name)
                elif client.service_is_ready() and (
                    time.monotonic() - last_sent.get(name, -math.inf) > RESEND_AFTER
                ):
                    futures[name].append(client.call_async(GetParameters.Request()))
                    last_sent[name] = time.monotonic()
            executor.spin_once(timeout_sec=READY_POLL)
        return sorted(set(clients) - answered)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


class GraphClient(Node):
    def __init__(self, name: str = "eg_ros_run") -> None:
        super().__init__(name)
        self.progress: Progress | None = None
        self.status = ""  # the explorer's last explore/status, while follow() runs
        self.call_times = CallTimes(keep_rows=True)  # cpu_load.py reads every call
        self._kept_clients: dict[str, Client] = {}
        self.create_subscription(Progress, "progress", self._on_progress, LATCHED_QOS)

    def _on_progress(self, msg: Progress) -> None:
        self.progress = msg

    def _on_status(self, msg: String) -> None:
        self.status = msg.data

    # Fast DDS delivers every response of a service to every client of it, each discarding the ones
    # for others (ros2/rmw_fastrtps#559). So wait_ready's clients live only while they wait: held
    # through a run they would take in the explorer's answers at every step. call() keeps its
    # clients: a new client per call made every call wait for discovery, and the server for the new
    # reader (up to 100 ms each).
    def wait_ready(
        self,
        services: list[str],
        timeout: float,
        check_alive: Callable[[], None],
        recover: Callable[[], None] = lambda: None,
        recover_after: float = math.inf,
    ) -> None:
        """Return once every one of ``services`` is served; TimeoutError naming those missing
        after ``timeout`` s, ``recover`` called every ``recover_after`` s before.

        All clients at once, looked at every READY_POLL s: one client after the other, each
        waited for in rclpy's wait_for_service sleeps of 0.25 s, cost at least 0.25 s per
        service."""
        deadline = time.monotonic() + timeout
        clients = {
            name: self.create_client(service_type(name), name, qos_profile=SERVICE_QOS)
            for name in services
        }
        recovery = Recovery(recover, recover_after)
        try:
            while missing := [name for name, c in clients.items() if not c.service_is_ready()]:
                check_alive()
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f"service(s) {', '.join(repr(n) for n in missing)} did not appear"
                        f" within {timeout} s"
                    )
                recovery.tick()
                time.sleep(READY_POLL)
        finally:
            for client in clients.values():
                self.destroy_client(client)

    def call(self, name: str, request, timeout: float = 60.0, resend_after: float = RESEND_AFTER):
        """The answer of service ``name`` to ``request``, sent again after ``resend_after`` s
        (doubling) while none comes; TimeoutError after ``timeout`` s. Every service of the graph
        is idempotent."""
        started = time.monotonic()
        if name not in self._kept_clients:
            self._kept_clients[name] = self.create_client(
                service_type(name), name, qos_profile=SERVICE_QOS
            )
        client = self._kept_clients[name]
        if not client.wait_for_service(timeout_sec=min(timeout, 10.0)):
            raise TimeoutError(f"service '{name}' is not available")
        response, sends = call_until_answered(
            client,
            request,
            lambda future, seconds: rclpy.spin_until_future_complete(
                self, future, timeout_sec=seconds
            ),
            resend_after,
            started + timeout,
            servers=lambda: self.count_services(client.srv_name),
        )
        if response is None:
            raise TimeoutError(
                f"service '{name}' did not answer within {timeout} s ({sends} sends)"
            )
        self.call_times.add(name, time.monotonic() - started, sends)
        return response

    def send_goal(
        self, action: ActionClient, goal, timeout: float = 60.0, feedback_callback=None
    ) -> ClientGoalHandle:
        """The handle of ``goal`` (accepted or not), sent again after GOAL_RESEND_AFTER s
        (doubling) while no answer comes; TimeoutError after ``timeout`` s.

        An answer is lost when the server has not yet matched this client's reader, although
        wait_for_server saw the server (ros2/rclpy#1123). A resent goal preempts its first copy,
        should that one have arrived: the explorer runs the newest goal."""
        deadline, wait, sends = time.monotonic() + timeout, GOAL_RESEND_AFTER, 0
        if not action.wait_for_server(timeout_sec=timeout):
            raise TimeoutError(f"no server of the action appeared within {timeout} s")
        while (remaining := deadline - time.monotonic()) > 0:
            future = action.send_goal_async(goal, feedback_callback=feedback_callback)
            sends += 1
            rclpy.spin_until_future_complete(self, future, timeout_sec=min(wait, remaining))
            if future.done():
                return future.result()
            wait *= 2
        raise TimeoutError(f"the goal was not answered within {timeout} s ({sends} sends)")

    def set_parameter(self, node: str, name: str, value: str | int | float):
        """Set one parameter of ``node`` (through call(), so a lost answer is resent); its
        SetParametersResult."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

        kinds = {
            str: (ParameterType.PARAMETER_STRING, "string_value"),
            int: (ParameterType.PARAMETER_INTEGER, "integer_value"),
            float: (ParameterType.PARAMETER_DOUBLE, "double_value"),
        }
        kind, field = kinds[type(value)]
        parameter = Parameter(name=name, value=ParameterValue(type=kind, **{field: value}))
        return self.call(
            f"{node}/set_parameters", SetParameters.Request(parameters=[parameter]), timeout=30.0
        ).results[0]

    def follow(
        self,
        steps: int,
        check_alive: Callable[[], None],
        on_progress: Callable[[Progress], None] | None,
        stall_timeout: float = math.inf,
        recover: Callable[[], None] = lambda: None,
        recover_after: float = math.inf,
    ) -> Progress:
        """Spin until the explorer reports ``steps`` steps done; the last progress message.

        ``recover`` is called each time no progress came for ``recover_after`` s more while the
        run was not paused, and StalledError is raised once none came for ``stall_timeout`` s: a
        node that is alive but stuck would otherwise leave the run waiting for ever, as no
        process died for check_alive to see."""
        seen, moved = -1, time.monotonic()
        recovery = Recovery(recover, recover_after)
        status = self.create_subscription(
            String, "explore/status", self._on_status, STATUS_QOS
        )
        try:
            while (
                self.progress is None
                or self.progress.steps_done < steps
                or self.progress.steps_total != steps
            ):
                done = None if self.progress is None else self.progress.steps_done
                rclpy.spin_once(self, timeout_sec=0.2)
                check_alive()
                if self.status == PAUSED or (
                    self.progress is not None and self.progress.steps_done != done
                ):
                    moved = time.monotonic()
                    recovery.progressed()
                elif time.monotonic() - moved > stall_timeout:
                    raise StalledError(
                        f"no progress for {stall_timeout:g} s at step {done or 0} of {steps},"
                        " though every node is alive"
                    )
                else:
                    recovery.tick()
                if (
                    self.progress is not None
                    and self.progress.steps_done != seen
                    and on_progress is not None
                ):
                    seen = self.progress.steps_done
                    on_progress(self.progress)
        finally:
            self.destroy_subscription(status)
        if on_progress is not None and self.progress.steps_done != seen:
            on_progress(self.progress)
        return self.progress

    def transitions(self, count: int, chunk: int = MAX_TRANSITIONS_PER_ANSWER) -> np.ndarray:
        """(count, 4) [state, action, next_state, reset_to] of every executed step, from the
        gridworld."""
        rows = []
        while len(rows) < count:
            response = self.call(
                "gridworld/transitions",
                GetTransitions.Request(first_step=len(rows), count=min(chunk, count - len(rows))),
            )
            if not response.success or not response.transitions:
                raise RuntimeError(
                    f"gridworld/transitions: {response.message or 'no transitions returned'}"
                )
            for msg in response.transitions:
                if msg.step != len(rows):
                    raise RuntimeError(
                        f"gridworld/transitions returned step {msg.step} where {len(rows)} was due"
                    )
                rows.append((msg.state, msg.action, msg.next_state, msg.reset_to))
        return np.array(rows, dtype=np.int64).reshape(-1, 4)

    def snapshot(
        self,
        steps: int = 0,
        check_alive: Callable[[], None] = lambda: None,
        timeout: float = 60.0,
        recover: Callable[[], None] = lambda: None,
        recover_after: float = math.inf,
    ) -> dict:
        """The model's sequence, observation total and alpha, once it has applied ``steps``
        transitions: the model is beside the step's chain, and after a gridworld's restart it
        catches up from the gridworld's record, so it may finish after the explorer.

        As in follow(), with the model's sequence for progress and an unanswered call for none:
        ``recover`` is called each time none came for ``recover_after`` s more, and TimeoutError,
        naming both counts, is raised once none came for ``timeout`` s."""
        applied, moved = -1, time.monotonic()
        recovery = Recovery(recover, recover_after)
        while True:
            try:
                response = self.call(
                    "model/snapshot", GetSnapshot.Request(), timeout=min(timeout, recover_after)
                )
            except TimeoutError:
                response = None
            if response is not None and response.sequence >= steps:
                break
            if response is not None and response.sequence != applied:
                applied, moved = response.sequence, time.monotonic()
                recovery.progressed()
            check_alive()
            if time.monotonic() - moved > timeout:
                raise TimeoutError(
                    f"the model has applied {max(applied, 0)} of the {steps} executed steps, and"
                    f" none for {timeout:g} s"
                )
            recovery.tick()
            rclpy.spin_once(self, timeout_sec=0.1)
        return {
            "sequence": response.sequence,
            "total": float(np.sum(response.counts)),
            "alpha": response.alpha,
        }

    def landscape(self, horizon: int) -> np.ndarray:
        # Computing a landscape takes long: a resend would only queue the same work again.
        response = self.call(
            "empowerment/landscape",
            GetLandscape.Request(horizon=horizon),
            timeout=600.0,
            resend_after=600.0,
        )
        if not response.success:
            raise RuntimeError(f"empowerment/landscape: {response.message}")
        return np.asarray(response.empowerment)
