"""gridworld: the true world, of any kind (the paper's grid, a map, a Gymnasium env). Executes
actions, publishes states and transitions, serves probes; publishes the world's shape on `world`,
from which the other nodes learn it, and its map where it has one."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node

from eg_ros.core.work_bounds import MAX_TRANSITIONS_PER_ANSWER, check_hypothetical_states
from eg_ros.core.world import GridWorld, World, noise_spec
from eg_ros.transition_record import Step, TransitionLog, TransitionRecord
from eg_ros.nodes.answers import answers
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.maps import check_live_thresholds, grid_of_live_map, when_map_arrives
from eg_ros.nodes.messages import (
    cell_centre,
    FRAME,
    grid_message,
    probe_to_msg,
    shape_to_msg,
    transition_to_msg,
)
from eg_ros.nodes.qos import LATCHED_QOS, LATEST_QOS, SERVICE_QOS, STREAM_QOS
from eg_ros.worlds import make_world, record_identity
from eg_ros.nodes.parameters import declare_settings
from eg_ros.settings import check
from eg_ros_interfaces.msg import ProbeResult, State, Transition as TransitionMsg, WorldInfo
from eg_ros_interfaces.srv import Execute, GetTransitions, Probe


class GridworldNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("gridworld", **node_options)
        self.values = values = declare_settings(self, "gridworld")
        self.record = None
        if values["map_topic"]:
            check_live_thresholds(values)  # before waiting: a bad value is refused at start

            def from_live_map(live: OccupancyGrid) -> None:
                grid = grid_of_live_map(live, values, values["map_topic"])
                noise = noise_spec(values["noise"]) or "none"
                self.start(GridWorld(grid, noise, values["lava_reset_after"], values["seed"]))

            when_map_arrives(self, values["map_topic"], "the live map", from_live_map)
        else:
            self.start(
                make_world(values, values["noise"], values["lava_reset_after"], values["seed"])
            )

    def start(self, world: World) -> None:
        """Serve ``world``: resume it from the record, then publish and serve."""
        values = self.values
        self.world, self.shape = world, world.shape
        self.grid = self.shape.grid  # None: a world without a map
        # The executed steps: the record when there is one (nothing in memory), else a compact log.
        self.history: TransitionLog | TransitionRecord = TransitionLog()
        if values["world_record"]:
            self.record = TransitionRecord(
                values["world_record"],
                record_identity(values, ("world", "noise", "lava_reset_after", "seed")),
            )
            self.world.resume(self.record.transitions())
            self.history = self.record
        self.state_pub = self.create_publisher(State, "state", LATCHED_QOS)
        self.transition_pub = self.create_publisher(TransitionMsg, "transition", STREAM_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, "agent_pose", 10)
        self.probe_pub = self.create_publisher(ProbeResult, "probe_result", LATEST_QOS)
        self.map_pub = self.create_publisher(OccupancyGrid, "map", LATCHED_QOS)
        self.world_pub = self.create_publisher(WorldInfo, "world", LATCHED_QOS)
        self.create_service(Execute, "execute", self.execute, qos_profile=SERVICE_QOS)
        self.create_service(Probe, "probe", self.probe, qos_profile=SERVICE_QOS)
        self.create_service(
            GetTransitions, "~/transitions", self.transitions, qos_profile=SERVICE_QOS
        )
        now = self.get_clock().now().to_msg()
        self.world_pub.publish(shape_to_msg(self.shape, now))
        if self.grid is not None:
            self.map_pub.publish(grid_message(self.grid, None, now))
        self.publish_state(reset=False)
        self.get_logger().info(
            f"world '{values['world']}' with {self.world.n_states} states, agent at state "
            f"{self.world.state}, seed {self.world.seed}"
        )
        if self.history:
            self.get_logger().info(
                f"resumed from the record {self.record.path} after {len(self.history)} steps"
            )

    def destroy_node(self) -> None:
        if self.record is not None:
            self.record.close()  # checkpoints the WAL into the one file a user copies
        super().destroy_node()

    def publish_state(self, reset: bool, stamp: Time | None = None, later: bool = False) -> None:
        """Publish the state (and pose) the world is in now; ``later``: once the current service
        callback has answered."""
        stamp = self.get_clock().now().to_msg() if stamp is None else stamp
        msg = State()
        msg.header.stamp, msg.header.frame_id = stamp, FRAME
        msg.step, msg.state, msg.reset = self.world.step_count, self.world.state, reset
        msg.x = msg.y = -1  # a world without a map
        messages = [(self.state_pub, msg)]
        if self.grid is not None:
            cell = int(self.shape.state_cells[self.world.state])
            msg.x, msg.y = (int(v) for v in self.grid.cells[cell])
        # A volatile topic: a pose nobody receives is lost anyway, so skip the work.
        if self.grid is not None and self.pose_pub.get_subscription_count() > 0:
            pose = PoseStamped()
            pose.header = msg.header
            pose.pose.position.x, pose.pose.position.y = cell_centre(self.grid, cell)
            pose.pose.orientation.w = 1.0
            messages.append((self.pose_pub, pose))
        if later and self.executor is not None:
            self.executor.create_task(publish_all, messages)
        else:
            publish_all(messages)

    def _check_probe(self, samples: int, horizon: int) -> None:
        """ValueError naming the bound unless a probe of ``samples`` trajectories of every action
        sequence of ``horizon`` steps is within the work bounds: checked before anything else."""
        if samples < 1:
            raise ValueError(f"samples = {samples} must be a whole number >= 1")
        check_hypothetical_states(self.world.n_actions, horizon, samples, horizon)

    def _probe(self, samples: int, horizon: int):
        data = (
            self.world.probe(samples)[:, :, None]
            if horizon == 1
            else self.world.probe_sequences(horizon, samples)
        )
        return probe_to_msg(data, self.world.step_count, self.world.state)

    @answers("execute")
    def execute(self, request: Execute.Request, response: Execute.Response) -> Execute.Response:
        step = int(request.step)
        if not 0 <= int(request.action) < self.world.n_actions:
            raise ValueError(
                f"action index {request.action} out of range; actions are"
                f" 0..{self.world.n_actions - 1} ({', '.join(self.shape.action_names)})"
            )
        # The work of the whole request is checked before the step: a refused request executes
        # nothing.
        if request.try_outs > 0:
            check("samples", int(request.try_outs))
        probe_horizon = max(1, int(request.probe_horizon))
        if request.probe_samples > 0:
            self._check_probe(int(request.probe_samples), probe_horizon)
        transition = None  # the step executed now, if any
        if step < self.world.step_count:
            # A retried request: answer with what happened, never step twice.
            executed = self.history[step]
            if executed.action != request.action:
                raise ValueError(
                    f"step {step} was already executed with action {executed.action}, "
                    f"not {request.action}"
                )
            response.transition = transition_to_msg(executed, self.get_clock().now().to_msg())
            response.message = f"step {step} was already executed; returning its transition"
        elif step > self.world.step_count:
            raise ValueError(
                f"step {step} is ahead of the world, which has executed"
                f" {self.world.step_count} steps; execute steps in order"
            )
        else:
            try_outs = ()
            if request.try_outs > 0:
                n, action = int(request.try_outs), int(request.action)
                try_outs = (
                    self.world.try_outs(action, n)
                    if request.fresh_try_outs
                    else self.world.probe(n)[action]
                )
            transition = Step.of(self.world.step(int(request.action)), try_outs)
            # Durable (with a record) before the step is announced
            self.history.append(transition)
            # One message and one stamp for the stream, the answer and the state.
            response.transition = transition_to_msg(
                transition, self.get_clock().now().to_msg()
            )
            self.transition_pub.publish(response.transition)
        if request.probe_samples > 0 and step + 1 == self.world.step_count:
            response.probe = self._probe(int(request.probe_samples), probe_horizon)
            # Beside the transition, the empowerment node has all the next decision needs, and
            # computes it while this answer travels to the explorer (its parameter anticipate).
            self.probe_pub.publish(response.probe)
        if transition is not None:
            # Once the answer is sent: the explorer waits for it, no node of the graph for this.
            self.publish_state(
                transition.reset_to >= 0, response.transition.header.stamp, later=True
            )
        return response

    @answers("probe")
    def probe(self, request: Probe.Request, response: Probe.Response) -> Probe.Response:
        horizon = max(1, int(request.horizon))
        self._check_probe(int(request.samples), horizon)
        if request.step != self.world.step_count:
            raise ValueError(
                f"probe for step {request.step}, but the world is at step"
                f" {self.world.step_count}"
            )
        response.probe = self._probe(int(request.samples), horizon)
        return response

    @answers("transitions")
    def transitions(
        self, request: GetTransitions.Request, response: GetTransitions.Response
    ) -> GetTransitions.Response:
        first, count = int(request.first_step), min(int(request.count), MAX_TRANSITIONS_PER_ANSWER)
        if first > len(self.history):
            raise ValueError(f"first_step {first} beyond the {len(self.history)} executed")
        chosen = self.history[first:first + count]
        stamp = self.get_clock().now().to_msg()
        response.transitions = [transition_to_msg(t, stamp) for t in chosen]
        return response


def publish_all(messages: list[tuple]) -> None:
    """Publish each (publisher, message) pair, in order."""
    for publisher, msg in messages:
        publisher.publish(msg)


def main(args: list[str] | None = None) -> int:
    return spin(GridworldNode, args)


def console_script() -> None:
    """``ros2 run eg_ros gridworld``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
