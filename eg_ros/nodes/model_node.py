"""model: the Dirichlet posteriors. Applies every transition exactly once and in order, serves the
posterior and the gains of ig, pe and novelty."""

from __future__ import annotations

import time

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from eg_ros.core.criteria import check_served, compute_gains
from eg_ros.core.models import forward_model
from eg_ros.core.shape import WorldShape
from eg_ros.core.explorer import learn
from eg_ros.core.work_bounds import MAX_TRANSITIONS_PER_ANSWER
from eg_ros.core.world import Transition
from eg_ros.transition_record import Step, TransitionRecord
from eg_ros.nodes.parameters import declare_settings
from eg_ros.nodes.answers import RetryLater, answers
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.gate import SequenceGate
from eg_ros.nodes.maps import learn_world
from eg_ros.nodes.messages import transition_from_msg, transition_to_msg
from eg_ros.nodes.samples import request_key, request_samples, request_settings
from eg_ros.nodes.qos import SERVICE_QOS, STREAM_QOS
from eg_ros_interfaces.msg import ModelUpdate, Transition as TransitionMsg
from eg_ros_interfaces.srv import ComputeGains, GetSnapshot, GetTransitions

CATCH_UP_PERIOD = 0.5
#: Seconds after which an unanswered repair request (the gridworld died meanwhile) is sent again.
REPAIR_TIMEOUT = 5.0


class ModelNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("model", **node_options)
        self.values = declare_settings(self, "model")
        self.record = None
        learn_world(self, self.start)

    def start(self, shape: WorldShape) -> None:
        """Learn a world of ``shape``: rebuild the posterior from the record, then subscribe and
        serve."""
        values = self.values
        support = values["support"]
        self.model = forward_model(
            shape, values["alpha"], support, values["model_storage"]
        )
        self.support = support
        self.applied = SequenceGate()
        self._pending: dict[int, Transition] = {}
        self._unfit_step = -1
        self._repairing = False
        self._repair_sent = 0.0
        if values["model_record"]:
            self.record = TransitionRecord(
                values["model_record"],
                {
                    "world": shape.digest(),
                    "alpha": self.model.alpha,
                    "support": support,
                },
            )
            for step in self.record.transitions():
                learn(self.model, step, step.learnt)
            self.applied.set(self.record.count)
        # Reentrant: a gains request awaiting a transition must not block the subscription that
        # brings it.
        group = ReentrantCallbackGroup()
        self.update_pub = self.create_publisher(ModelUpdate, "model_update", STREAM_QOS)
        self.create_subscription(
            TransitionMsg, "transition", self.on_transition, STREAM_QOS, callback_group=group
        )
        self.history_client = self.create_client(
            GetTransitions, "gridworld/transitions", qos_profile=SERVICE_QOS, callback_group=group
        )
        self.create_service(
            GetSnapshot, "~/snapshot", self.snapshot, qos_profile=SERVICE_QOS, callback_group=group
        )
        self.create_service(
            ComputeGains,
            "~/compute_gains",
            self.compute_gains,
            qos_profile=SERVICE_QOS,
            callback_group=group,
        )
        self.create_timer(0.1, self.applied.expire, callback_group=group)
        self.get_logger().info(
            f"Dirichlet model over {shape.n_states} states and {shape.n_actions} actions, alpha"
            f" {self.model.alpha}, "
            f"support {support}"
        )
        if self.applied.value:
            self.get_logger().info(
                f"rebuilt from the record {self.record.path}: {self.applied.value} transitions"
            )
        # Whatever the gridworld executed while this node was down, or announced while it was not
        # listening, arrives through the repair path: asking costs one small request per period.
        self.create_timer(CATCH_UP_PERIOD, self._ask_for_missed, callback_group=group)

    def destroy_node(self) -> None:
        if self.record is not None:
            self.record.close()  # checkpoints the WAL into the one file a user copies
        super().destroy_node()

    # -- the transition stream
    # -------------------------------------------------------------------------
    def on_transition(self, msg: TransitionMsg) -> None:
        self.receive(transition_from_msg(msg))

    def receive(self, transition: Transition) -> None:
        if transition.step < self.applied.value:
            return  # a duplicate: already applied
        if not self.fits(transition):
            return
        self._pending[transition.step] = transition
        self._apply_pending()
        if self._pending and not self._repairing:
            missing = self.applied.value
            self.get_logger().error(
                f"gap in the transition stream: expected step {missing}, received up to step "
                f"{max(self._pending)}; requesting the missing steps from the gridworld"
            )
            self._repairing = True
            self._request_repair(missing, min(self._pending) - missing)

    def fits(self, transition: Step) -> bool:
        """Whether this model can learn ``transition``; if not, say so once for its step.

        A transition that does not fit is neither applied nor queued: the gridworld keeps the step,
        and gains requests expecting it are answered RETRY_LATER until the explorer gives up and
        names the reason."""
        if transition.fits(self.model.n_states, self.model.n_actions):
            return True
        if transition.step != self._unfit_step:
            self._unfit_step = transition.step
            self.get_logger().error(
                f"transition {transition} does not fit this model of {self.model.n_states} "
                "states; is the model's world the gridworld's? It is not applied"
            )
        return False

    def _apply_pending(self) -> None:
        while self.applied.value in self._pending:
            transition = self._pending.pop(self.applied.value)
            learn(self.model, transition, transition.learnt)
            if self.record is not None:
                self.record.append(transition)  # durable before anyone is told
            update = ModelUpdate()
            update.header.stamp = self.get_clock().now().to_msg()
            update.sequence = self.applied.value + 1
            update.transition = transition_to_msg(transition, update.header.stamp)
            self.update_pub.publish(update)
            self.applied.set(self.applied.value + 1)

    def _ask_for_missed(self) -> None:
        """Fetch every transition the gridworld executed from our sequence on (usually none)."""
        if self._repairing and time.monotonic() - self._repair_sent > REPAIR_TIMEOUT:
            self.get_logger().warning(
                f"no answer from gridworld/transitions in {REPAIR_TIMEOUT} s; asking again"
            )
            self._repairing = False
        if self.history_client.service_is_ready() and not self._repairing:
            self._repairing = True
            self._request_repair(self.applied.value, MAX_TRANSITIONS_PER_ANSWER)

    def _request_repair(self, first: int, count: int) -> None:
        request = GetTransitions.Request(first_step=first, count=count)
        self._repair_sent = time.monotonic()
        future = self.history_client.call_async(request)
        future.add_done_callback(self._on_repair)

    def _on_repair(self, future) -> None:
        response = future.result()
        self._repairing = False
        if response is None or not response.success:
            self.get_logger().error(
                f"repair failed: {getattr(response, 'message', 'no response')}"
            )
            return
        before = self.applied.value
        for msg in response.transitions:
            transition = transition_from_msg(msg)
            if transition.step >= before and self.fits(transition):
                self._pending.setdefault(transition.step, transition)
        self._apply_pending()
        if self.applied.value > before:
            self.get_logger().info(
                f"caught up from the gridworld: model at sequence {self.applied.value}"
            )
        if len(response.transitions) == MAX_TRANSITIONS_PER_ANSWER:
            self._repairing = True
            self._request_repair(self.applied.value, MAX_TRANSITIONS_PER_ANSWER)

    # -- services
    # ----------------------------------------------------------------------------------------
    def snapshot(
        self, request: GetSnapshot.Request, response: GetSnapshot.Response
    ) -> GetSnapshot.Response:
        nonzero, counts = self.model.nonzero_counts()
        response.sequence = self.applied.value
        response.n_states, response.n_actions = self.model.n_states, self.model.n_actions
        response.alpha = self.model.alpha
        response.support = self.support
        response.indices = nonzero.astype(np.uint64).tolist()
        response.counts = counts.tolist()
        return response

    @answers("compute_gains")
    async def compute_gains(
        self, request: ComputeGains.Request, response: ComputeGains.Response
    ) -> ComputeGains.Response:
        response.units = "nats"
        check_served(request.criterion, "model")
        settings = request_settings(request_key(request))
        settings.check_work(self.model.n_actions, 1)  # before anything they size is computed
        timeout = self.values["wait_timeout"]
        expected = int(request.expected_sequence)
        if (
            expected > self.applied.value
            and not self._repairing
            and self.history_client.service_is_ready()
        ):
            # The caller has seen transitions this node has not (lost messages, or a restart):
            # fetch them.
            self._repairing = True
            self._request_repair(
                self.applied.value,
                min(expected - self.applied.value, MAX_TRANSITIONS_PER_ANSWER),
            )
        if not await self.applied.reached(expected, timeout):
            raise RetryLater(
                f"the model has applied {self.applied.value} transitions, the request expects "
                f"{request.expected_sequence}; still waiting after {timeout} s"
            )
        self.model.check_state(request.state)
        samples = request_samples(self.model, request, settings)
        result = compute_gains(self.model, int(request.state), settings, samples)
        response.sequence = self.applied.value
        response.gains = result.gains.tolist()
        response.gaps = [0.0] * len(result.gains)
        response.certified = True
        return response


def main(args: list[str] | None = None) -> int:
    return spin(ModelNode, args)


def console_script() -> None:
    """``ros2 run eg_ros model``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
