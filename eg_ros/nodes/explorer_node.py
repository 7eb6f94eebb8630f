"""explorer: the loop of Algorithm 1 over the graph. Criterion, horizon and objective swap live.

The loop is a script-style client as in nav2_simple_commander: it sends a request and spins the
node's executor until the future completes, so parameter requests and subscriptions are served
while it waits and no callback ever blocks. It runs in the executor's own thread: handing each
answer from an executor thread to a loop thread would cost a GIL hand-off per request
(bench/benchmark_ros_floor.py measures both)."""

from __future__ import annotations

import time

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import Executor
from rclpy.node import Node

from eg_ros.core.criteria import gain_servers
from eg_ros.core.explorer import ExplorerConfig, plan_from_gains
from eg_ros.core.shape import grid_shape
from eg_ros.core.world import ACTIONS, N_ACTIONS, Transition
from eg_ros.nodes.parameters import declare_settings
from eg_ros.settings import NODE_SETTINGS
from eg_ros.nodes.answers import RETRY_LATER
from eg_ros.nodes.calls import call_until_answered, CallTimes
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.maps import learn_grid
from eg_ros.nodes.messages import grid_message, transition_from_msg
from eg_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS
from eg_ros_interfaces.msg import Progress, State
from eg_ros_interfaces.srv import ComputeGains, Execute, GetTransitions, Probe

#: The explorer's parameters that are fields of the core's ExplorerConfig.
CONFIG_PARAMETERS = tuple(
    name for name in NODE_SETTINGS["explorer"] if name in ExplorerConfig.__dataclass_fields__
)
#: Longest wait, s, for the first step's services to be discovered before the run starts (a
#: service still missing then is left to the calls' retries, which name it).
DISCOVERY_WAIT = 5.0


class ServiceUnavailable(RuntimeError):
    """A service did not answer within the retry budget."""


class ExplorerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("explorer", **node_options)
        self.values = declare_settings(self, "explorer", on_change=self.announce)
        self.grid = None
        self.refresh()
        self.check_work(self.config)  # a horizon too large for any map: refused before waiting
        self.add_on_set_parameters_callback(self.validate)
        self.call_times = CallTimes()
        self.executor_: Executor | None = None
        learn_grid(self, self.start)

    def start(self, grid) -> None:
        """Explore ``grid``: the clients, publishers and counts (drive() then runs the loop)."""
        self.grid = grid
        self.shape = grid_shape(grid, ACTIONS)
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
        self._first_state: State | None = None
        # Only the first state is needed (the step to start or resume at); later ones come with
        # each answer.
        self._state_subscription = self.create_subscription(
            State, "state", self.on_state, LATCHED_QOS
        )
        n_states = self.grid.n_states
        self.visits = np.zeros(n_states, dtype=np.int64)
        self.action_counts = np.zeros(N_ACTIONS, dtype=np.int64)
        self.lava_entries = self.resets = 0
        #: Wall time of every step executed (a step's decision, when it makes one, and its
        #: execution), seconds: what a user watching the run feels is its slowest step.
        self.step_seconds: list[float] = []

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
        channel = (
            1
            if self.grid is None
            else self.shape.channel_states("neighbours", config.horizon)
        )
        config.gain_settings().check_work(N_ACTIONS, channel)

    def validate(self, parameters) -> SetParametersResult:
        """Refuse a value that makes no valid configuration, with the reason; the run goes on
        unchanged."""
        changes = {p.name: p.value for p in parameters if p.name in CONFIG_PARAMETERS}
        try:
            config = self.current_config(changes)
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
                    self.executor_.spin_until_future_complete,
                    self.values["resend_after"],
                    time.monotonic() + self.values["service_timeout"],
                    client.service_is_ready,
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

    def _spin_for(self, seconds: float) -> None:
        """Serve callbacks (parameter requests, ...) for ``seconds`` instead of sleeping."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor_.spin_once(timeout_sec=left)

    # -- the loop
    # ---------------------------------------------------------------------------------------
    def on_state(self, msg: State) -> None:
        if self._first_state is None:
            self._first_state = msg

    def gains(self, config: ExplorerConfig, state: int, step: int, probe) -> np.ndarray:
        settings = config.gain_settings()
        n_candidates = len(settings.candidates(N_ACTIONS))
        criterion = settings.criterion_entry
        if criterion.server is None:
            # Computed here, with no model: the table's gain function of such a criterion needs
            # none.
            sequences = settings.candidates(N_ACTIONS)
            return criterion.gains(None, state, settings, sequences, None, None).gains
        request = ComputeGains.Request(
            criterion=config.criterion,
            state=state,
            horizon=config.horizon,
            objective=config.objective,
            gain_mode=config.gain_mode,
            samples=config.samples,
            batches=config.batches,
            seed=config.seed,
            step=step,
            expected_sequence=step,
        )
        if config.gain_mode == "oracle":
            # The sizes the probe declares (the server checks its data against them).
            if probe is None or (probe.candidates, probe.samples, probe.length) != (
                n_candidates,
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
        server = criterion.server
        response = self.call(self.gain_clients[server], request, f"{server}/compute_gains")
        if not response.success:
            raise RuntimeError(f"{server}/compute_gains refused: {response.message}")
        return np.asarray(response.gains)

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
                GetTransitions.Request(first_step=done, count=steps - done),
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

    def publish_progress(self, done: int, total: int, rate: float) -> None:
        msg = Progress()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.steps_done, msg.steps_total, msg.steps_per_second = done, total, rate
        config = self.config
        msg.criterion, msg.horizon, msg.objective = (
            config.criterion,
            config.horizon,
            config.objective,
        )
        msg.visits = self.visits.astype(np.uint64).tolist()
        msg.action_counts = self.action_counts.astype(np.uint64).tolist()
        msg.lava_entries, msg.resets = self.lava_entries, self.resets
        if self.step_seconds:
            milliseconds = np.asarray(self.step_seconds) * 1e3
            msg.step_p50_ms, msg.step_p99_ms = np.percentile(milliseconds, (50, 99)).tolist()
            msg.step_max_ms = float(milliseconds.max())
        else:
            msg.step_p50_ms = msg.step_p99_ms = msg.step_max_ms = float("nan")
        self.progress_pub.publish(msg)
        self.visitation_pub.publish(
            grid_message(self.grid, self.shape.cell_values(self.visits), msg.header.stamp)
        )

    def drive(self, executor: Executor) -> None:
        """Run the exploration in ``executor``'s thread (common.spin calls this, then keeps
        spinning so the node still serves its parameters and latched topics after the run, unless
        ``exit_when_done``: then the process ends with code 0).

        A run that cannot go on (a service gone past every retry, a refused request) ends the
        process with exit code 1: a node that stayed up without exploring left its supervisor
        waiting for ever, while a dead one is named, and respawned to resume from the gridworld's
        step, by the orchestration script."""
        self.executor_ = executor
        try:
            self._run()
        except (ServiceUnavailable, RuntimeError) as error:
            self.get_logger().error(f"exploration stopped: {error}")
            raise SystemExit(1) from None
        finally:
            self.get_logger().info(self.call_times.summary())
            if self.values["call_log"]:
                self.call_times.write(self.values["call_log"])
        if self.values["exit_when_done"]:
            raise SystemExit(0)

    def _run(self) -> None:
        while self.grid is None or self._first_state is None:
            self.executor_.spin_once(timeout_sec=0.25)
        self.destroy_subscription(self._state_subscription)
        step, state = int(self._first_state.step), int(self._first_state.state)
        total = self.values["steps"]
        self.get_logger().info(f"exploring from state {state} at step {step} for {total} steps")
        if step:
            self.recount(step)
        self.await_services(self.config)
        started, plan, probe, first = time.monotonic(), [], None, step
        while step < total:
            step_started = time.monotonic()
            config = self.config
            if not plan:
                plan = plan_from_gains(
                    config, self.gains(config, state, step, probe), step, N_ACTIONS
                )
            action = plan.pop(0)
            probe_next = not plan and config.needs_samples and config.gain_mode == "oracle"
            length = config.horizon if config.objective == "sequence" else 1
            response = self.call(
                self.execute_client,
                Execute.Request(
                    step=step,
                    action=action,
                    probe_samples=config.samples * config.batches if probe_next else 0,
                    probe_horizon=length,
                    try_outs=config.samples if config.learns_try_outs else 0,
                ),
                "execute",
            )
            if not response.success:
                raise RuntimeError(f"execute refused: {response.message}")
            transition = transition_from_msg(response.transition)
            self.count(transition)
            self.step_seconds.append(time.monotonic() - step_started)
            step, state = step + 1, transition.state_after
            probe = response.probe if probe_next else None
            if transition.reset_to >= 0 and plan:
                plan, probe = [], None  # a lava reset cuts a sequence short; probe the new cell
            if step % self.values["progress_every"] == 0 or step == total:
                self.publish_progress(
                    step, total, (step - first) / max(time.monotonic() - started, 1e-9)
                )
        self.publish_progress(step, total, (step - first) / max(time.monotonic() - started, 1e-9))
        self.get_logger().info(f"done: {step} steps")


def main(args: list[str] | None = None) -> int:
    return spin(ExplorerNode, args)


def console_script() -> None:
    """``ros2 run eg_ros explorer``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
