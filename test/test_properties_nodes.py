"""Property-based tests of the nodes' surfaces, in process on a private rclpy Context: every
parameter through its node's validation, and every service request field over its type's whole
range. Properties: every request is answered (never an internal error, never a node that stops
answering); a refused parameter or request changes nothing; an accepted one does what it says."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.exceptions import ParameterNotDeclaredException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from eg_ros.core.explorer import ExplorerConfig  # noqa: E402
from eg_ros.core.world import N_ACTIONS  # noqa: E402
from eg_ros.nodes.answers import OK, REFUSED, RETRY_LATER  # noqa: E402
from eg_ros.nodes.calls import call_until_answered  # noqa: E402
from eg_ros.nodes.empowerment_node import EmpowermentNode  # noqa: E402
from eg_ros.nodes.explorer_node import CONFIG_PARAMETERS, ExplorerNode  # noqa: E402
from eg_ros.nodes.gridworld_node import GridworldNode  # noqa: E402
from eg_ros.nodes.model_node import ModelNode  # noqa: E402
from eg_ros.nodes.qos import SERVICE_QOS  # noqa: E402
from eg_ros.run.domains import claim_domain_id  # noqa: E402
from eg_ros.settings import NODE_SETTINGS, SETTINGS  # noqa: E402
from eg_ros_interfaces.msg import ProbeResult  # noqa: E402
from eg_ros_interfaces.srv import (  # noqa: E402
    ComputeGains,
    Execute,
    GetLandscape,
    GetSnapshot,
    GetTransitions,
    Probe,
)

MODULE_SETTINGS = settings(
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
UINT8, UINT32, UINT64 = 2**8 - 1, 2**32 - 1, 2**64 - 1


def wide(top: int, usual: int = 12):
    """Mostly small values, where the work is, and the type's whole range."""
    return st.one_of(st.integers(0, usual), st.integers(0, top), st.just(top))


class Graph:
    """The gridworld, model and empowerment nodes and an explorer node (which waits for the map
    and explores nothing: its steps are 0), with a client, on one executor."""

    def __init__(self, context) -> None:
        steps = [Parameter("steps", value=0)]
        self.gridworld = GridworldNode(context=context)
        self.model = ModelNode(context=context)
        self.empowerment = EmpowermentNode(
            context=context, parameter_overrides=[Parameter("wait_timeout", value=0.05)]
        )
        self.explorer = ExplorerNode(context=context, parameter_overrides=steps)
        self.client = rclpy.create_node("hostile_client", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes = {
            "gridworld": self.gridworld,
            "model": self.model,
            "empowerment": self.empowerment,
            "explorer": self.explorer,
        }
        for node in (*self.nodes.values(), self.client):
            self.executor.add_node(node)
        self.model.set_parameters([Parameter("wait_timeout", value=0.05)])
        self.clients = {}
        deadline = time.monotonic() + 60
        while getattr(self.empowerment, "model", None) is None or self.explorer.grid is None:
            assert time.monotonic() < deadline, "the in-process graph did not start"
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, kind, name: str, request, timeout: float = 60.0):
        if name not in self.clients:
            self.clients[name] = self.client.create_client(kind, name, qos_profile=SERVICE_QOS)
            assert self.clients[name].wait_for_service(timeout_sec=20.0)
        response, _ = call_until_answered(
            self.clients[name],
            request,
            self.executor.spin_until_future_complete,
            timeout,
            time.monotonic() + timeout,
        )
        assert response is not None, f"{name} did not answer {request} within {timeout} s"
        return response

    def world_now(self) -> tuple[int, int]:
        return self.gridworld.world.step_count, self.gridworld.world.state


@pytest.fixture(scope="module")
def graph():
    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    graph = None
    try:
        graph = Graph(context)
        yield graph
    finally:
        # Every node destroyed before the domain is free again: a node left alive would answer
        # the next test's requests on a reused domain.
        for node in ([] if graph is None else [*graph.nodes.values(), graph.client]):
            node.destroy_node()
        rclpy.shutdown(context=context)
        lock.close()


def answered_properly(response, service: str) -> None:
    assert response.status in (OK, RETRY_LATER, REFUSED), service
    assert response.success == (response.status == OK), service
    if response.status != OK:
        assert response.message and not response.message.startswith("internal error"), (
            service,
            response.message,
        )


# -- parameters --------------------------------------------------------------------------------
ros_values = st.one_of(
    st.booleans(),
    wide(2**63 - 1).map(lambda v: v * (-1 if v % 3 == 0 else 1)),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["eg", "ig", "sequence", "predictive", "bits", "change", "first", "all"]),
    st.lists(st.integers(-10, 10), min_size=1, max_size=3),
)
ROS_TYPE = {bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER,
            float: Parameter.Type.DOUBLE, str: Parameter.Type.STRING}


def expected_acceptance(graph: Graph, node: str, name: str, value) -> bool:
    """The rule: a live parameter of the node, of its ROS type, within its setting's rule, and
    for the explorer a configuration within the work bounds the servers hold it to."""
    if name not in NODE_SETTINGS[node]:
        return False
    setting = SETTINGS[name]
    if not setting.live or Parameter.Type.from_parameter_value(value) != ROS_TYPE[setting.type]:
        return False
    try:
        setting.check(value)
        if node == "explorer" and name in CONFIG_PARAMETERS:
            values = {n: graph.explorer.values[n] for n in CONFIG_PARAMETERS}
            config = ExplorerConfig(**{**values, name: value})
            states = graph.explorer.shape.channel_states("neighbours", config.horizon)
            config.gain_settings().check_work(N_ACTIONS, states)
    except ValueError:
        return False
    return True


@MODULE_SETTINGS
@given(
    node=st.sampled_from(sorted(NODE_SETTINGS)),
    name=st.one_of(st.sampled_from(sorted(SETTINGS)), st.text(min_size=1, max_size=8)),
    value=ros_values,
)
def test_every_parameter_is_accepted_exactly_when_its_rule_holds(graph, node, name, value):
    target = graph.nodes[node]
    before = dict(target.values)
    try:
        [result] = target.set_parameters([Parameter(name, value=value)])
    except ParameterNotDeclaredException:
        assert name not in NODE_SETTINGS[node]
        return
    assert result.successful == expected_acceptance(graph, node, name, value), result.reason
    if result.successful:
        assert target.values[name] == SETTINGS[name].check(value)
        target.set_parameters([Parameter(name, value=before[name])])  # the next example's start
        assert target.values == before
    else:
        assert result.reason and target.values == before


# -- requests ----------------------------------------------------------------------------------
texts = st.sampled_from(["", "eg", "ig", "pe", "novelty", "random", "action", "sequence",
                         "oracle", "predictive", "Eg", "x" * 40])
probes = st.builds(
    ProbeResult,
    step=wide(UINT64),
    state=wide(UINT32, 80),
    candidates=wide(UINT32, 6),
    samples=wide(UINT32, 10),
    length=wide(UINT32, 3),
    next_states=st.lists(wide(UINT32, 80), max_size=60),
)
gains_requests = st.builds(
    ComputeGains.Request,
    criterion=texts,
    state=wide(UINT32, 80),
    horizon=wide(UINT32, 3),
    objective=texts,
    gain_mode=texts,
    samples=wide(UINT32, 10),
    batches=wide(UINT32, 3),
    seed=wide(UINT64),
    step=wide(UINT64, 50),
    expected_sequence=st.one_of(st.just(0), wide(UINT64, 50)),
    probe=probes,
)


def candidates_of(request) -> int:
    length = max(1, request.horizon) if request.objective == "sequence" else 1
    return N_ACTIONS**length


@MODULE_SETTINGS
@given(request=gains_requests, server=st.sampled_from(["empowerment", "model"]))
def test_any_gains_request_is_answered_and_changes_nothing(graph, request, server):
    world, applied = graph.world_now(), graph.model.applied.value
    response = graph.call(ComputeGains, f"{server}/compute_gains", request)
    answered_properly(response, server)
    if response.success:
        assert len(response.gains) == candidates_of(request)
        assert all(math.isfinite(g) for g in response.gains)
    assert graph.world_now() == world and graph.model.applied.value == applied


@MODULE_SETTINGS
@given(
    step=st.one_of(st.just(None), wide(UINT64, 60)),
    action=wide(UINT8, 6),
    probe_samples=wide(UINT32, 12),
    probe_horizon=wide(UINT32, 3),
    try_outs=wide(UINT32, 12),
)
def test_any_execute_request_steps_once_or_is_refused_and_steps_nothing(
    graph, step, action, probe_samples, probe_horizon, try_outs
):
    before = graph.world_now()
    request = Execute.Request(
        step=before[0] if step is None else step,  # None: the world's own step, a valid one
        action=action,
        probe_samples=probe_samples,
        probe_horizon=probe_horizon,
        try_outs=try_outs,
    )
    response = graph.call(Execute, "execute", request)
    answered_properly(response, "execute")
    after = graph.world_now()
    if not response.success:
        assert after == before
    elif request.step == before[0]:
        assert after[0] == before[0] + 1 and response.transition.step == before[0]
        assert len(response.transition.try_outs) == try_outs
        if probe_samples:
            probe = response.probe
            assert (probe.candidates, probe.samples, probe.length) == (
                N_ACTIONS ** max(1, probe_horizon), probe_samples, max(1, probe_horizon)
            )
    else:
        assert after == before  # a step executed before: its transition again
    # The model and the mirror follow every step the world executes.
    deadline = time.monotonic() + 20
    while graph.empowerment.mirrored.value < after[0] or graph.model.applied.value < after[0]:
        assert time.monotonic() < deadline, "the model or the mirror stopped following"
        graph.executor.spin_once(timeout_sec=0.02)


@MODULE_SETTINGS
@given(
    request=st.one_of(
        st.builds(Probe.Request, step=wide(UINT64, 60), samples=wide(UINT32, 12),
                  horizon=wide(UINT32, 3)),
        st.builds(GetTransitions.Request, first_step=wide(UINT64, 60), count=wide(UINT32, 20)),
        st.builds(GetLandscape.Request, horizon=wide(UINT32, 4)),
        st.just(GetSnapshot.Request()),
    )
)
def test_any_read_request_is_answered_and_changes_nothing(graph, request):
    service = {
        Probe.Request: (Probe, "probe"),
        GetTransitions.Request: (GetTransitions, "gridworld/transitions"),
        GetLandscape.Request: (GetLandscape, "empowerment/landscape"),
        GetSnapshot.Request: (GetSnapshot, "model/snapshot"),
    }[type(request)]
    world, applied = graph.world_now(), graph.model.applied.value
    response = graph.call(*service, request)
    if not isinstance(request, GetSnapshot.Request):
        answered_properly(response, service[1])
    if isinstance(request, GetTransitions.Request) and response.success:
        steps = [t.step for t in response.transitions]
        assert steps == list(range(request.first_step, request.first_step + len(steps)))
        assert len(steps) <= request.count
    if isinstance(request, GetLandscape.Request) and response.success:
        assert len(response.empowerment) == graph.gridworld.world.n_states
        assert np.isfinite(response.empowerment).all()
    assert graph.world_now() == world and graph.model.applied.value == applied


def test_after_every_hostile_request_the_graph_still_serves_a_plain_one(graph):
    step, state = graph.world_now()
    answer = graph.call(
        ComputeGains,
        "empowerment/compute_gains",
        ComputeGains.Request(
            criterion="eg", state=state, horizon=2, samples=10, batches=1,
            gain_mode="predictive", step=step, expected_sequence=step,
        ),
        timeout=10.0,
    )
    assert answer.success and len(answer.gains) == N_ACTIONS, answer.message
