"""The empowerment node's mirror and its anticipation, in process on a private rclpy Context: the
mirror follows the transition stream and resyncs across a gap, and a decision's gains computed
ahead are the gains the request would have computed, taken only by a request with the same
inputs."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from eg_ros.core.criteria import compute_gains  # noqa: E402
from eg_ros.core.world import GridWorld  # noqa: E402
from eg_ros.nodes.anticipation import Anticipated  # noqa: E402
from eg_ros.nodes.calls import call_until_answered  # noqa: E402
from eg_ros.nodes.empowerment_node import EmpowermentNode  # noqa: E402
from eg_ros.nodes.gridworld_node import GridworldNode  # noqa: E402
from eg_ros.nodes.messages import shape_to_msg  # noqa: E402
from eg_ros.nodes.model_node import ModelNode  # noqa: E402
from eg_ros.nodes.qos import LATCHED_QOS, LATEST_QOS, SERVICE_QOS, STREAM_QOS  # noqa: E402
from eg_ros_interfaces.msg import ProbeResult, Transition, WorldInfo  # noqa: E402
from eg_ros_interfaces.srv import ComputeGains, Execute  # noqa: E402

HORIZON = 2


def spin_until(executor, condition, timeout: float = 20.0, state=lambda: "") -> None:
    """Spin until ``condition()``; the failure says what ``state()`` says."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out {state()}"
        executor.spin_once(timeout_sec=0.05)


def call(executor, client, request):
    assert client.wait_for_service(timeout_sec=20.0)
    response, _ = call_until_answered(
        client, request, executor.spin_until_future_complete, 5.0, time.monotonic() + 30
    )
    assert response is not None and response.success, getattr(response, "message", None)
    return response


def test_gains_computed_ahead_are_the_requests_own_and_only_its_inputs_take_them(ros_context):
    context = ros_context
    gridworld = GridworldNode(context=context)
    model, empowerment = ModelNode(context=context), EmpowermentNode(context=context)
    client = rclpy.create_node("client", context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in (gridworld, model, empowerment, client):
        executor.add_node(node)
    execute = client.create_client(Execute, "execute", qos_profile=SERVICE_QOS)
    gains = client.create_client(
        ComputeGains, "empowerment/compute_gains", qos_profile=SERVICE_QOS
    )
    spin_until(executor, lambda: getattr(empowerment, "model", None) is not None)

    def step(step: int, action: int):
        """Execute ``step``, asking for the probe of the next decision, as the explorer does."""
        request = Execute.Request(
            step=step, action=action, probe_samples=10, probe_horizon=1, try_outs=10
        )
        return call(executor, execute, request)

    def request(step: int, answer, probe=None) -> ComputeGains.Request:
        return ComputeGains.Request(
            criterion="eg",
            state=answer.transition.next_state,
            horizon=HORIZON,
            objective="action",
            gain_mode="oracle",
            samples=10,
            batches=1,
            step=step,
            expected_sequence=step,
            probe=answer.probe if probe is None else probe,
        )

    # The first request has no predecessor whose settings could be anticipated.
    call(executor, gains, request(1, step(0, 1)))
    assert empowerment.counts.computed == 1 and empowerment.counts.taken == 0
    for number, action in enumerate((3, 0, 4), start=1):
        answer = step(number, action)
        spin_until(
            executor,
            lambda: empowerment.anticipated is not None
            and empowerment.anticipated.step == number + 1,
        )
        ahead: Anticipated = empowerment.anticipated
        # The same computation from the same inputs, done here.
        own = compute_gains(
            ahead.model, ahead.state, ahead.settings, ahead.samples, ahead.warm
        )
        response = call(executor, gains, request(number + 1, answer))
        assert empowerment.counts.taken == number
        assert np.array_equal(response.gains, own.gains)
        assert np.array_equal(response.gaps, own.candidate_gaps)
        assert response.sequence == number + 1
    # A probe delivered after its request was answered is not computed again.
    late = client.create_publisher(ProbeResult, "probe_result", LATEST_QOS)
    spin_until(executor, lambda: late.get_subscription_count() >= 1)
    late.publish(answer.probe)
    settle = time.monotonic() + 0.5
    spin_until(executor, lambda: time.monotonic() > settle)
    assert empowerment.anticipated is None
    # Another probe (the same states in another order) is another input: computed on request.
    answer = step(4, 2)
    spin_until(executor, lambda: empowerment.anticipated is not None)
    probe = answer.probe
    probe.next_states = list(reversed(probe.next_states))
    call(executor, gains, request(5, answer, probe))
    assert empowerment.counts.taken == 3 and empowerment.counts.computed == 2
    # One computation ahead per request: a client that stops asking (its criterion swapped to one
    # the model serves) is not followed step after step.
    step(5, 1)
    spin_until(executor, lambda: empowerment.anticipated.step == 6)
    assert empowerment.counts.wasted == 1  # the reversed probe's step's
    step(6, 0)
    spin_until(executor, lambda: empowerment.mirrored.value == 7)
    assert empowerment.anticipated.step == 6 and empowerment.counts.wasted == 1
    # Switched off, nothing is computed ahead, even after a request.
    empowerment.set_parameters([Parameter("anticipate", value=False)])
    call(executor, gains, request(8, step(7, 3)))
    step(8, 3)
    spin_until(executor, lambda: empowerment.mirrored.value == 9)
    assert empowerment.anticipated.step == 6 and empowerment.counts.computed == 3


def test_the_mirror_follows_the_transition_stream_and_resyncs_when_it_misses_some(ros_context):
    context = ros_context
    source = rclpy.create_node("source", context=context)
    world_pub = source.create_publisher(WorldInfo, "world", LATCHED_QOS)
    shape = GridWorld.from_preset("open_room").shape
    world_pub.publish(shape_to_msg(shape, source.get_clock().now().to_msg()))
    model, empowerment = ModelNode(context=context), EmpowermentNode(context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in (source, model, empowerment):
        executor.add_node(node)
    transitions = source.create_publisher(Transition, "transition", STREAM_QOS)
    spin_until(executor, lambda: getattr(empowerment, "model", None) is not None)
    spin_until(
        executor,
        lambda: transitions.get_subscription_count() >= 2,
        state=lambda: f"with {transitions.get_subscription_count()} subscriptions",
    )

    def publish(step: int) -> None:
        transitions.publish(
            Transition(step=step, state=step, action=1, next_state=step + 1, reset_to=-1)
        )

    def agree(sequence: int) -> bool:
        if empowerment.mirrored.value != sequence or model.applied.value != sequence:
            return False
        mirrored, learnt = empowerment.model.nonzero_counts(), model.model.nonzero_counts()
        return all(np.array_equal(a, b) for a, b in zip(mirrored, learnt))

    for step in (0, 1, 3):  # step 2 lost
        publish(step)
    spin_until(executor, lambda: empowerment.mirrored.value == 2)
    # The gap outlasts GAP_PATIENCE: the mirror takes the model's snapshot (at 2 as well) and
    # holds step 3 until step 2 arrives.
    spin_until(executor, lambda: empowerment._resyncing)
    spin_until(executor, lambda: not empowerment._resyncing)
    publish(2)
    spin_until(executor, lambda: agree(4))
    # A transition only the model receives (as after a gridworld's restart): the request that
    # expects it makes the mirror take the model's snapshot.
    stream = next(s for s in empowerment.subscriptions if s.topic_name == "/transition")
    empowerment.destroy_subscription(stream)
    publish(4)
    spin_until(executor, lambda: model.applied.value == 5)
    client = rclpy.create_node("client", context=context)
    executor.add_node(client)
    gains = client.create_client(
        ComputeGains, "empowerment/compute_gains", qos_profile=SERVICE_QOS
    )
    request = ComputeGains.Request(
        criterion="eg", state=5, horizon=1, gain_mode="predictive", samples=2, step=5,
        expected_sequence=5,
    )
    assert call(executor, gains, request).sequence == 5
    assert agree(5)
