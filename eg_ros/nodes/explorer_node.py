"""explorer: the loop of Algorithm 1 over the graph, steered the ROS way. Criterion, horizon and
objective swap live; the ``explore`` action runs goals (feedback, cancel, preemption),
``explore/resume`` pauses and resumes, ``explore/status`` says what it does, ``explore/markers``
shows why it chooses.

The loop is a script-style client as in nav2_simple_commander: it sends a request and spins the
node's executor until the future completes, so parameter requests and subscriptions are served
while it waits and no callback ever blocks. It runs in the executor's own thread: handing each
answer from an executor thread to a loop thread would cost a GIL hand-off per request
(bench/benchmark_ros_floor.py measures both)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import Bool, String
from visualization_msgs.msg import MarkerArray

from eg_ros.core.criteria import candidate_length, gain_servers
from eg_ros.core.explorer import ExplorerConfig, choice_at, plan_of_choice
from eg_ros.core.shape import WorldShape
from eg_ros.core.work_bounds import MAX_TRANSITIONS_PER_ANSWER
from eg_ros.core.world import Transition
from eg_ros.exit_codes import UNDISCOVERED
from eg_ros.nodes.parameters import declare_settings
from eg_ros.settings import NODE_SETTINGS
from eg_ros.nodes.answers import RETRY_LATER
from eg_ros.nodes.calls import call_until_answered, CallTimes, Latencies, spin_until_done
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.goals import (
    COMPLETE,
    FAILED,
    IDLE,
    PAUSED,
    RESUMED,
    STARTED,
    Goal,
    goal_problem,
)
from eg_ros.nodes.latched import take_undelivered
from eg_ros.nodes.maps import learn_world, REMIND_EVERY
from eg_ros.nodes.markers import decision_markers, landscape_markers
from eg_ros.nodes.messages import grid_message, probe_from_msg, transition_from_msg
from eg_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS, STATUS_QOS
from eg_ros.nodes.samples import gains_request
from eg_ros_interfaces.action import Explore
from eg_ros_interfaces.msg import Progress, State
from eg_ros_interfaces.srv import ComputeGains, Execute, GetTransitions, Probe

#: The explorer's parameters that are fields of the core's ExplorerConfig.
CONFIG_PARAMETERS = tuple(
    name for name in NODE_SETTINGS["explorer"] if name in ExplorerConfig.__dataclass_fields__
)
#: Longest wait, s, for the first step's services to be discovered before the run starts (a
#: service still missing then is left to the calls' retries, which name it).
DISCOVERY_WAIT = 5.0
#: Seconds of one spin while the explorer waits (see _spin_for).
SPIN_SLICE = 0.05
#: Longest wait, s, for the gridworld's state once its world came: both are published together.
STATE_WAIT = 30.0


class ServiceUnavailable(RuntimeError):
    """A service did not answer within the retry budget."""


class Undiscovered(RuntimeError):
    """The gridworld stays unseen from this process: a new process may discover it."""


class ExplorerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("explorer", **node_options)
        self.values = declare_settings(self, "explorer", on_change=self.announce)
        self.grid, self.shape = None, None
        self.refresh()
        self.check_work(self.config)  # a horizon too large for any map: refused before waiting
        self.add_on_set_parameters_callback(self.validate)
        # Every call's row only where a CSV of them is asked for: a long run keeps no list.
        self.call_times = CallTimes(keep_rows=bool(self.values["call_log"]))
        self.executor_: Executor | None = None
        self.explore_action: ActionServer | None = None
        learn_world(self, self.start)

    def destroy_node(self) -> None:
        # rclpy's destroy_node leaves a node's action servers alive: the action would stay on the
        # graph, served by nobody, until the garbage collector freed this node.
        if self.explore_action is not None:
            self.explore_action.destroy()
            self.explore_action = None
        super().destroy_node()

    def start(self, shape: WorldShape) -> None:
        """Explore a world of ``shape``: the clients, publishers, the action and the counts
        (drive() then runs the loop)."""
        self.shape, self.grid = shape, shape.grid
        self.check_work(self.config)
        self.execute_client = self.create_client(Execute, "execute", qos_profile=SERVICE_QOS)
        self.probe_client = self.create_client(Probe, "probe", qos_profile=SERVICE_QOS)
        self.history_client = self.create_client(
            GetTransitions, "gridworld/transitions", qos_profile=SERVICE_QOS
        )
        self.gain_clients = {
            name: self.create_client(
                ComputeGains, f"{name}/compute_gains", qos_profile=SERVICE_QOS
            )
            for name in gain_servers()
        }
        self.progress_pub = self.create_publisher(Progress, "progress", LATCHED_QOS)
        self.visitation_pub = self.create_publisher(OccupancyGrid, "visitation", LATCHED_QOS)
        self.status_pub = self.create_publisher(String, "explore/status", STATUS_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, "explore/markers", LATCHED_QOS)
        self.create_subscription(Bool, "explore/resume", self.on_resume, 10)
        if self.grid is not None:
            self.create_subscription(
                OccupancyGrid, "empowerment_landscape", self.on_landscape, LATCHED_QOS
            )
        # Reentrant: an executing goal awaits its result while the loop runs the goal.
        self.explore_action = ActionServer(
            self,
            Explore,
            "explore",
            execute_callback=self.execute_goal,
            goal_callback=self.on_goal,
            handle_accepted_callback=self.on_accepted,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self.goal: Goal | None = None
        self.pending: list[Goal] = []
        self.paused = False
        self.decision: Decision | None = None
        self.plan: list[int] = []
        self.probe = None
        self._first_state: State | None = None
        # Only the first state is needed (the step to start or resume at); later ones come with
        # each answer.
        self._state_subscription = self.create_subscription(
            State, "state", self.on_state, LATCHED_QOS
        )
        self.visits = np.zeros(shape.n_states, dtype=np.int64)
        self.action_counts = np.zeros(shape.n_actions, dtype=np.int64)
        self.lava_entries = self.resets = 0
        #: Wall time of every step executed (a step's decision, when it makes one, and its
        #: execution), seconds: what a user watching the run feels is its slowest step.
        self.step_seconds = Latencies()

    # -- parameters
    # -----------------------------------------------------------------------------------
    def current_config(self, overrides: dict | None = None) -> ExplorerConfig:
        values = {name: self.values[name] for name in CONFIG_PARAMETERS}
        values.update(overrides or {})
        return ExplorerConfig(**values)

    def check_work(self, config: ExplorerConfig) -> None:
        """WorkTooLargeError or ChannelTooLargeError (naming the bound) for a configuration whose
        requests could never fit the work bounds (on any map before the map is known); the
        model's support is the model node's, so this assumes the smaller channels of
        ``neighbours`` (the empowerment service refuses a request that does not fit its
        model)."""
        if self.shape is None:  # as if every world had two actions and one-state channels
            config.gain_settings().check_work(2, 1)
            return
        channel = self.shape.channel_states("neighbours", config.horizon)
        config.gain_settings().check_work(self.shape.n_actions, channel)

    def validate(self, parameters) -> SetParametersResult:
        """Refuse a value that makes no valid configuration, with the reason; the run goes on
        unchanged."""
        changes = {p.name: p.value for p in parameters if p.name in CONFIG_PARAMETERS}
        try:
            config = self.current_config(changes)  # each value against its setting's rule
            if changes and self.shape is None:
                # Whether a horizon or a batch fits depends on the world's actions and states.
                raise ValueError(
                    f"{', '.join(changes)}: the explorer has not learnt its world yet (it waits"
                    " for the gridworld's `world`); set it again once it explores"
                )
            self.check_work(config)
        except (ValueError, TypeError, MemoryError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def refresh(self) -> None:
        """The configuration the loop decides with, from the current parameters: at start and
        after every accepted change, not at every step (a validated configuration per step is not
        free)."""
        self.config = self.current_config()

    def announce(self, parameters) -> None:
        self.refresh()
        changed = [f"{p.name}={p.value}" for p in parameters if p.name in CONFIG_PARAMETERS]
        if changed:
            self.get_logger().info(f"now {', '.join(changed)}: takes effect at the next decision")

    # -- calls with bounded retries
    # ---------------------------------------------------------------------
    def call(self, client, request, what: str):
        """The answer to ``request``: a lost answer is made up for by sending the request again
        after ``resend_after`` s, a server's RETRY_LATER or absence by waiting backoffs of at most
        ``max_backoff``."""
        backoff, started, sends = 0.1, time.monotonic(), 0
        for attempt in range(1, self.values["max_attempts"] + 1):
            if client.wait_for_service(timeout_sec=backoff if attempt > 1 else 1.0):
                response, sent = call_until_answered(
                    client,
                    request,
                    self._spin_until,
                    self.values["resend_after"],
                    time.monotonic() + self.values["service_timeout"],
                    client.service_is_ready,
                    lambda: self.count_services(client.srv_name),
                )
                sends += sent
                if response is not None and response.status != RETRY_LATER:
                    self.call_times.add(client.srv_name, time.monotonic() - started, sends)
                    return response
                # No answer: the server is gone (its respawned successor gets the request again) or
                # stuck.
                reason = response.message if response is not None else f"no answer in {sent} sends"
            else:
                reason = f"service {client.srv_name} unavailable"
            self.get_logger().warning(
                f"{what}: {reason}; retrying in {backoff:.1f} s (attempt {attempt})"
            )
            self._spin_for(backoff)
            backoff = min(backoff * 2, self.values["max_backoff"])
        attempts = self.values["max_attempts"]
        raise ServiceUnavailable(f"{what}: no answer after {attempts} attempts")

    def await_services(self, config: ExplorerConfig) -> None:
        """Serve callbacks until the services of the first step are discovered, for at most
        DISCOVERY_WAIT s: a process started beside its servers discovers them only after a while,
        and that is the explorer's start-up, not the first step's latency."""
        server = config.gain_settings().criterion_entry.server
        clients = [self.execute_client, *([self.gain_clients[server]] if server else [])]
        deadline = time.monotonic() + DISCOVERY_WAIT
        for client in clients:
            while not client.service_is_ready() and time.monotonic() < deadline:
                self._spin_for(0.05)

    def _spin_until(self, future: Future, seconds: float) -> None:
        spin_until_done(self.executor_, future, seconds, SPIN_SLICE)

    def _spin_for(self, seconds: float) -> None:
        """Serve callbacks (parameter requests, ...) for ``seconds`` instead of sleeping.

        Always the same timeout: rclpy's SingleThreadedExecutor restarts its search for ready
        callbacks whenever spin_once's arguments change, and a running goal's execute coroutine,
        first in every search, then starves every other callback (ros2/rclpy#1159)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor_.spin_once(timeout_sec=SPIN_SLICE)

    # -- the loop
    # ---------------------------------------------------------------------------------------
    def on_state(self, msg: State) -> None:
        if self._first_state is None:
            self._first_state = msg

    def await_first_state(
        self, look_every: float = REMIND_EVERY, give_up_after: float = STATE_WAIT
    ) -> State:
        """The gridworld's latched state, delivered by the executor or, every ``look_every`` s
        without it, taken from the subscription's reader (take_undelivered); RuntimeError after
        ``give_up_after`` s without one, so that the node ends and its respawn discovers the
        graph afresh.

        The world and the state come from the gridworld together, yet a respawned explorer
        once had the world and no publisher of the state at all for a minute (a gap in its
        process's discovery), until the run's stall timeout."""
        started = looked = time.monotonic()
        while self._first_state is None:
            self.executor_.spin_once(timeout_sec=0.25)
            if self._first_state is None and time.monotonic() - looked >= look_every:
                looked = time.monotonic()
                subscription = self._state_subscription
                taken = take_undelivered(self, subscription, "the gridworld's state")
                if taken is not None:
                    return taken
                topic = subscription.topic_name
                execute = self.resolve_service_name(self.execute_client.srv_name)
                known = (
                    f"{self.count_publishers(topic)} publisher(s) of it,"
                    f" {self.count_services(execute)} of {execute} known"
                )
                if looked - started >= give_up_after:
                    raise Undiscovered(
                        f"no state from the gridworld on {topic} {give_up_after:g} s after its"
                        f" world came ({known}): ending, so that a new process discovers it"
                    )
                self.get_logger().info(f"waiting for the gridworld's state on {topic} ({known})")
        return self._first_state

    def gains(self, config: ExplorerConfig, state: int, step: int, probe):
        """The (C,) gains of the candidates at ``state`` (nats), and the probe they came from
        (None: none was drawn)."""
        settings = config.gain_settings()
        sequences = settings.candidates(self.shape.n_actions)
        criterion = settings.criterion_entry
        if criterion.server is None:
            # Computed here, with no model: the table's gain function of such a criterion needs
            # none.
            return criterion.gains(None, state, settings, sequences, None, None).gains, None
        request = gains_request(config, state, step)
        if config.gain_mode == "oracle":
            # The sizes the probe declares (the server checks its data against them).
            if probe is None or (probe.candidates, probe.samples, probe.length) != (
                len(sequences),
                settings.draws,
                settings.trajectory_length,
            ):
                response = self.call(
                    self.probe_client,
                    Probe.Request(
                        step=step, samples=settings.draws, horizon=settings.trajectory_length
                    ),
                    "probe",
                )
                if not response.success:
                    raise RuntimeError(f"probe refused: {response.message}")
                probe = response.probe
            request.probe = probe
        else:
            probe = None
        server = criterion.server
        response = self.call(self.gain_clients[server], request, f"{server}/compute_gains")
        if not response.success:
            raise RuntimeError(f"{server}/compute_gains refused: {response.message}")
        return np.asarray(response.gains), probe

    def count(self, transition: Transition) -> None:
        """Add an executed step to the visitation, action, lava-entry and reset counts."""
        self.visits[transition.state] += 1
        self.action_counts[transition.action] += 1
        self.lava_entries += self.shape.trap_entries(transition.state, transition.next_state)
        self.resets += int(transition.reset_to >= 0)

    def recount(self, steps: int) -> None:
        """Resuming a run (after a restart): count the steps already executed from the gridworld's
        history."""
        while int(self.visits.sum()) < steps:
            done = int(self.visits.sum())
            response = self.call(
                self.history_client,
                GetTransitions.Request(
                    first_step=done, count=min(steps - done, MAX_TRANSITIONS_PER_ANSWER)
                ),
                "gridworld/transitions",
            )
            if not response.success or not response.transitions:
                raise RuntimeError(
                    f"cannot resume: gridworld/transitions answered '{response.message}'"
                )
            for msg in response.transitions[: steps - done]:
                self.count(transition_from_msg(msg))
        self.get_logger().info(
            f"resumed a run at step {steps}: counts rebuilt from the gridworld's history"
        )

    def publish_progress(self, total: int) -> None:
        """The run's progress: steps done against ``total`` (the goal's last step; 0: none)."""
        msg = Progress()
        msg.header.stamp = self.get_clock().now().to_msg()
        elapsed = max(time.monotonic() - self.started, 1e-9)
        msg.steps_done, msg.steps_total = self.step, total
        msg.steps_per_second = (self.step - self.first) / elapsed
        config = self.config
        msg.criterion, msg.horizon, msg.objective = (
            config.criterion,
            config.horizon,
            config.objective,
        )
        msg.visits = self.visits.astype(np.uint64).tolist()
        msg.action_counts = self.action_counts.astype(np.uint64).tolist()
        msg.lava_entries, msg.resets = self.lava_entries, self.resets
        msg.step_p50_ms, msg.step_p99_ms, msg.step_max_ms = (
            self.step_seconds.percentile(q) * 1e3 for q in (50, 99, 100)
        )
        self.progress_pub.publish(msg)
        if self.grid is not None:
            cells = self.shape.cell_values(self.visits)
            self.visitation_pub.publish(grid_message(self.grid, cells, msg.header.stamp))

    def coverage(self) -> float:
        return float(np.count_nonzero(self.visits) / self.shape.n_states)

    # -- goals: the explore action, explore/resume, explore/status
    # ----------------------------------------------------------------------
    def announce_status(self, status: str) -> None:
        self.status_pub.publish(String(data=status))
        self.get_logger().info(f"status: {status}")

    def goal_problem(self, request: Explore.Goal) -> str:
        """Why a goal cannot run ('' if it can): its steps, or a criterion the parameter refuses
        (with the parameter's reason)."""
        problem = goal_problem(int(request.steps), self.step)
        if not problem and request.criterion:
            result = self.validate([Parameter("criterion", value=request.criterion)])
            problem = "" if result.successful else f"criterion: {result.reason}"
        return problem

    def on_goal(self, request: Explore.Goal) -> GoalResponse:
        problem = self.goal_problem(request)
        if problem:
            self.get_logger().warning(f"explore goal rejected: {problem}")
            self.announce_status(f"goal rejected: {problem}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def on_accepted(self, handle: ServerGoalHandle) -> None:
        # Preempt: the running goal (and any not started yet) ends at the next step boundary.
        for goal in [self.goal, *self.pending]:
            if goal is not None:
                goal.preempted = True
        handle.execute()

    async def execute_goal(self, handle: ServerGoalHandle) -> Explore.Result:
        """The action's execution: the loop (drive) runs the goal; this waits for its result."""
        goal = Goal(handle, int(handle.request.steps), handle.request.criterion)
        self.pending.append(goal)
        return await goal.done

    def on_resume(self, msg: Bool) -> None:
        """explore/resume: false pauses the running goal at the next step boundary, true resumes
        it (m-explore-ros2's topic)."""
        if msg.data == (not self.paused):
            return
        self.paused = not msg.data
        if self.goal is not None:
            self.announce_status(PAUSED if self.paused else RESUMED)

    def on_landscape(self, msg: OccupancyGrid) -> None:
        """Show a published landscape as coloured cells."""
        values = np.flipud(np.asarray(msg.data, dtype=float).reshape(msg.info.height, -1))
        cells = values[self.grid.cells[:, 1], self.grid.cells[:, 0]]
        self.markers_pub.publish(landscape_markers(self.grid, cells, msg.header.stamp))

    def begin(self, goal: Goal) -> None:
        goal.first_step = self.step
        if goal.criterion and goal.criterion != self.values["criterion"]:
            self.set_parameters([Parameter("criterion", value=goal.criterion)])
        self.goal = goal
        self.announce_status(STARTED)
        if self.paused:
            self.announce_status(PAUSED)
        self.get_logger().info(
            f"exploring from state {self.state} at step {self.step}"
            + (f" for {goal.steps} steps" if goal.steps else " until cancelled")
        )

    def finish(self, status: int, message: str) -> None:
        goal, self.goal = self.goal, None
        goal.finish(status, self.step, self.coverage(), message)
        self.get_logger().info(self.call_times.summary())
        if self.values["call_log"]:
            self.call_times.write(self.values["call_log"])  # every call so far, at each goal's end
        self.publish_progress(goal.end or 0)
        self.publish_markers()
        self.announce_status(
            COMPLETE
            if status == Explore.Result.SUCCEEDED
            else f"{FAILED}: {message}" if status == Explore.Result.FAILED else IDLE
        )

    def feedback(self, goal: Goal) -> None:
        if goal.handle is None:
            return
        msg = Explore.Feedback(
            steps_done=goal.steps_done(self.step),
            step=self.step,
            coverage=self.coverage(),
            criterion=self.config.criterion,
        )
        if self.decision is not None:
            msg.state, msg.candidate = self.decision.state, self.decision.candidate
            msg.actions, msg.gains = self.decision.actions, self.decision.gains.tolist()
        goal.handle.publish_feedback(msg)

    def publish_markers(self) -> None:
        if self.grid is None or self.decision is None:
            return
        decision = self.decision
        self.markers_pub.publish(
            decision_markers(
                self.grid,
                int(self.shape.state_cells[decision.state]),
                decision.gains,
                decision.candidate,
                None if decision.ends is None else self.shape.state_cells[decision.ends],
                self.get_clock().now().to_msg(),
            )
        )

    # -- the loop
    # ---------------------------------------------------------------------------------------
    def drive(self, executor: Executor) -> None:
        """Run the explorer in ``executor``'s thread (executor.spin calls this): goals one after
        another, the start-up goal first, serving callbacks whenever none runs; the process ends
        with code 0 after the start-up goal if ``exit_when_done``.

        A run that cannot go on (a service gone past every retry, a refused request) ends its
        goal FAILED and the process with exit code 1: a node that stayed up without exploring
        left its supervisor waiting for ever, while a dead one is named, and respawned to resume
        from the gridworld's step, by the orchestration script."""
        self.executor_ = executor
        try:
            self._run()
        except (ServiceUnavailable, RuntimeError) as error:
            self.get_logger().error(f"exploration stopped: {error}")
            if self.goal is not None:
                self.finish(Explore.Result.FAILED, str(error))
                self._spin_for(0.5)  # the result and the status reach their readers
            raise SystemExit(UNDISCOVERED if isinstance(error, Undiscovered) else 1) from None
        raise SystemExit(0)

    def _run(self) -> None:
        while self.shape is None:
            self.executor_.spin_once(timeout_sec=0.25)
        self._first_state = self.await_first_state()
        self.destroy_subscription(self._state_subscription)
        self.step, self.state = int(self._first_state.step), int(self._first_state.state)
        if self.step:
            self.recount(self.step)
        self.started, self.first = time.monotonic(), self.step
        startup = Goal(None, max(0, self.values["steps"] - self.step))
        if startup.steps:
            self.await_services(self.config)
            self.started = time.monotonic()  # the rate counts from the first step, not discovery
            self.begin(startup)
        else:
            self.announce_status(IDLE)
            self.publish_progress(self.values["steps"])
        while self.context.ok():
            if self.pending:
                if self.goal is not None:
                    self.finish(Explore.Result.CANCELED, "preempted by a newer goal")
                for stale in self.pending[:-1]:  # preempted before they started
                    stale.first_step = self.step
                    stale.finish(Explore.Result.CANCELED, self.step, self.coverage(), "preempted")
                goal = self.pending[-1]
                self.pending.clear()
                self.await_services(self.config)
                self.begin(goal)
            goal = self.goal
            if goal is not None and goal.stop_requested():
                self.finish(Explore.Result.CANCELED, f"cancelled at step {self.step}")
            elif goal is not None and goal.reached(self.step):
                self.finish(Explore.Result.SUCCEEDED, f"{goal.steps} steps explored")
                if goal is startup and self.values["exit_when_done"]:
                    self.get_logger().info(f"done: {self.step} steps")
                    return
            elif goal is None or self.paused:
                self._spin_for(0.1)
            else:
                self.take_step(goal)

    def take_step(self, goal: Goal) -> None:
        """One step of Algorithm 1: decide (when no plan is pending), execute, count."""
        step_started = time.monotonic()
        config = self.config
        if not self.plan:
            gains, probe = self.gains(config, self.state, self.step, self.probe)
            choice = choice_at(config, gains, self.step)
            self.plan = plan_of_choice(config, choice, self.shape.n_actions)
            self.decision = Decision(self.state, choice, list(self.plan), gains, ends_of(probe))
        action = self.plan.pop(0)
        probe_next = not self.plan and config.needs_samples and config.gain_mode == "oracle"
        length = candidate_length(config.gain_settings())
        response = self.call(
            self.execute_client,
            Execute.Request(
                step=self.step,
                action=action,
                probe_samples=config.samples * config.batches if probe_next else 0,
                probe_horizon=length,
                try_outs=config.samples if config.learns_try_outs else 0,
                fresh_try_outs=config.update == "fresh_try_outs",
            ),
            "execute",
        )
        if not response.success:
            raise RuntimeError(f"execute refused: {response.message}")
        transition = transition_from_msg(response.transition)
        self.count(transition)
        self.step_seconds.add(time.monotonic() - step_started)
        self.step, self.state = self.step + 1, transition.state_after
        self.probe = response.probe if probe_next else None
        if transition.reset_to >= 0 and self.plan:
            self.plan, self.probe = [], None  # a lava reset cuts a sequence short
        done = goal.steps_done(self.step)
        if done % self.values["progress_every"] == 0 or goal.reached(self.step):
            self.publish_progress(goal.end or 0)
            self.feedback(goal)
            self.publish_markers()


@dataclass(frozen=True)
class Decision:
    """The last decision, for feedback and markers: its state, the chosen candidate and its
    actions, every candidate's gain (nats), and where each candidate's try-outs end most often
    (None without try-outs seen here)."""

    state: int
    candidate: int
    actions: list[int]
    gains: np.ndarray
    ends: np.ndarray | None


def ends_of(probe) -> np.ndarray | None:
    """(C,) the state each candidate's try-outs of a probe end in most often (None: no probe)."""
    if probe is None:
        return None
    finals = probe_from_msg(probe)[:, :, -1]
    return np.array([np.bincount(row).argmax() for row in finals], dtype=np.int64)


def main(args: list[str] | None = None) -> int:
    return spin(ExplorerNode, args)


def console_script() -> None:
    """``ros2 run eg_ros explorer``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
