"""Service calls that cannot hang: the answer a busy service's other clients crowd out, the resend
that makes up for a lost answer, and the bounded wait. In one process, on a private rclpy Context
and a domain of its own."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import qos_profile_services_default  # noqa: E402
from rcl_interfaces.srv import GetParameterTypes  # noqa: E402

from eg_ros.nodes.calls import call_until_answered  # noqa: E402
from eg_ros.nodes.qos import SERVICE_QOS  # noqa: E402
from eg_ros.run.domains import claim_domain_id  # noqa: E402

FLOOD = 50  # answers to the other client while ours waits: five times the default history's depth


@pytest.fixture
def busy_service():
    """A service that answers with a running count, and a second client flooding it from its own
    thread; yields (context, answers to the flooding client so far as a one-element list, the event
    that keeps the flood going)."""
    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    server = rclpy.create_node("server", context=context)
    served = [0]

    def answer(request, response):
        served[0] += 1
        response.types = [served[0] % 256]
        return response

    server.create_service(GetParameterTypes, "busy", answer, qos_profile=SERVICE_QOS)
    flooder = rclpy.create_node("flooder", context=context)
    flood_client = flooder.create_client(GetParameterTypes, "busy", qos_profile=SERVICE_QOS)
    flooded, running, flooding = [0], [True], threading.Event()
    flooding.set()

    def serve_and_flood():
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(server)
        executor.add_node(flooder)
        assert flood_client.wait_for_service(timeout_sec=10)
        while running[0] and context.ok():
            if not flooding.is_set():
                executor.spin_once(timeout_sec=0.01)  # still serving, no longer flooding
                continue
            future = flood_client.call_async(GetParameterTypes.Request())
            executor.spin_until_future_complete(future, timeout_sec=1.0)
            flooded[0] += future.done()

    thread = threading.Thread(target=serve_and_flood, daemon=True)
    thread.start()
    yield context, flooded, flooding
    running[0] = False
    thread.join(timeout=5)
    rclpy.shutdown(context=context)
    lock.close()


def not_scheduled_until(flooded: list[int], more: int, timeout: float = 20.0) -> None:
    """Stand for a process the scheduler does not run: take nothing until the other client had
    ``more`` answers."""
    target, deadline = flooded[0] + more, time.monotonic() + timeout
    while flooded[0] < target:
        assert (
            time.monotonic() < deadline
        ), f"the flooding client got {flooded[0]} answers, {target} due"
        time.sleep(0.01)


def victim(context, qos, flooding: threading.Event):
    """A client of the busy service whose answers are known to reach it; returns (node, client,
    executor)."""
    node = rclpy.create_node("victim", context=context)
    client = node.create_client(GetParameterTypes, "busy", qos_profile=qos)
    assert client.wait_for_service(timeout_sec=10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    # wait_for_service sees only our side of discovery; an answered call proves the server's
    # answers reach us too, so from here on only the history can lose an answer (a fixed sleep was
    # not enough on a busy host). The flood pauses meanwhile: in one process it could crowd out
    # even an answer we are waiting for.
    flooding.clear()
    response, _ = call_until_answered(
        client,
        GetParameterTypes.Request(),
        executor.spin_until_future_complete,
        resend_after=0.5,
        deadline=time.monotonic() + 20,
    )
    flooding.set()
    assert (
        response is not None
    ), "the server never answered the victim while nothing else called it"
    return node, client, executor


def test_an_answer_survives_other_clients_answers_only_with_the_graphs_service_history(
    busy_service,
):
    context, flooded, flooding = busy_service
    outcomes = {}
    for name, qos in (
        ("services default", qos_profile_services_default),
        ("SERVICE_QOS", SERVICE_QOS),
    ):
        node, client, executor = victim(context, qos, flooding)
        future = client.call_async(GetParameterTypes.Request())
        not_scheduled_until(flooded, FLOOD)
        executor.spin_until_future_complete(future, timeout_sec=3.0)
        outcomes[name] = future.done()
        executor.shutdown()
        node.destroy_node()
    # The default history (KEEP_LAST 10) lets the flood push our answer out; the graph's depth
    # keeps it.
    assert outcomes == {"services default": False, "SERVICE_QOS": True}, outcomes


def test_a_lost_answer_is_made_up_for_by_sending_the_request_again(busy_service):
    context, flooded, flooding = busy_service
    node, client, executor = victim(context, qos_profile_services_default, flooding)
    spins = []

    def spin(future, seconds):
        if not spins:
            not_scheduled_until(flooded, FLOOD)  # the first answer is crowded out, as above
            flooding.clear()  # (in one process the flood would crowd out every copy)
        spins.append(seconds)
        executor.spin_until_future_complete(future, timeout_sec=seconds)

    started = time.monotonic()
    response, sends = call_until_answered(
        client, GetParameterTypes.Request(), spin, resend_after=0.5, deadline=started + 10
    )
    assert response is not None and sends == 2
    assert 0.5 <= time.monotonic() - started < 10
    executor.shutdown()
    node.destroy_node()


def test_a_call_nobody_answers_ends_at_its_deadline_or_when_the_server_is_gone(ros_context):
    context = ros_context
    node = rclpy.create_node("lonely", context=context)
    client = node.create_client(GetParameterTypes, "nobody", qos_profile=SERVICE_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    started = time.monotonic()
    response, sends = call_until_answered(
        client,
        GetParameterTypes.Request(),
        executor.spin_until_future_complete,
        0.2,
        started + 1.0,
    )
    assert response is None and sends == 3  # sent at 0, 0.2 and 0.6 s; the deadline at 1 s
    assert 1.0 <= time.monotonic() - started < 3.0
    started = time.monotonic()
    response, sends = call_until_answered(
        client,
        GetParameterTypes.Request(),
        executor.spin_until_future_complete,
        0.2,
        started + 30,
        alive=client.service_is_ready,
    )
    assert response is None and sends == 1 and time.monotonic() - started < 1.0
    assert client._pending_requests == {}  # nothing left waiting for an answer


def test_a_respawned_server_is_sent_the_request_as_soon_as_it_appears(ros_context):
    # A killed server stays listed until discovery drops it, so the client still sees a server and
    # would wait out its doubling resends; here the dead one is a server nobody spins, and its
    # successor appears after the first send. Waiting for the next resend would take 20 s.
    context = ros_context
    dead = rclpy.create_node("dead", context=context)
    dead.create_service(GetParameterTypes, "respawned", lambda request, response: response)
    node = rclpy.create_node("caller", context=context)
    client = node.create_client(GetParameterTypes, "respawned", qos_profile=SERVICE_QOS)
    assert client.wait_for_service(timeout_sec=10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def respawn_then_spin(future, seconds):
        if len(executor.get_nodes()) == 1:
            successor = rclpy.create_node("successor", context=context)
            successor.create_service(
                GetParameterTypes, "respawned", lambda request, response: response
            )
            executor.add_node(successor)
        executor.spin_until_future_complete(future, timeout_sec=seconds)

    started = time.monotonic()
    response, sends = call_until_answered(
        client,
        GetParameterTypes.Request(),
        respawn_then_spin,
        resend_after=20.0,
        deadline=started + 30,
        servers=lambda: node.count_services(client.srv_name),
    )
    assert response is not None and sends >= 2
    assert time.monotonic() - started < 20.0


def test_the_explorer_starts_its_clock_once_its_first_steps_services_are_discovered(ros_context):
    # Discovering the servers is the explorer's start-up: counted in the first step, it would be
    # the run's slowest step. The explorer serves callbacks meanwhile, and goes on as soon as the
    # gridworld's execute and the criterion's compute_gains (appearing later here) are both seen.
    from eg_ros.core.world import GridWorld
    from eg_ros.nodes.explorer_node import DISCOVERY_WAIT, ExplorerNode
    from eg_ros_interfaces.srv import ComputeGains, Execute

    context = ros_context
    explorer = ExplorerNode(context=context)  # EG: served by the empowerment node
    explorer.start(GridWorld.from_preset("open_room").shape)
    servers = rclpy.create_node("servers", context=context)
    servers.create_service(Execute, "execute", lambda q, a: a, qos_profile=SERVICE_QOS)
    late = []

    def offer_gains():
        if not late:
            late.append(servers.create_service(
                ComputeGains, "empowerment/compute_gains", lambda q, a: a,
                qos_profile=SERVICE_QOS,
            ))

    servers.create_timer(0.5, offer_gains)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(explorer)
    executor.add_node(servers)
    explorer.executor_ = executor
    started = time.monotonic()
    explorer.await_services(explorer.config)
    waited = time.monotonic() - started
    assert late, "went on before compute_gains existed"
    assert explorer.execute_client.service_is_ready()
    assert explorer.gain_clients["empowerment"].service_is_ready()
    assert 0.5 <= waited < DISCOVERY_WAIT


def test_waiting_for_answers_on_the_events_executor_keeps_no_memory_per_call(busy_service):
    # rclpy's EventsExecutor.spin_until_future_complete keeps about 25 bytes a call in every block
    # of calls: about 12 KB a block of 500. spin_until_done, the explorer's wait, keeps nothing
    # per call once rclpy's and tracemalloc's pools are full. Under load the pools fill over
    # several blocks, growth falling block by block; a leak keeps every block above 12 KB.
    import tracemalloc

    from rclpy.experimental import EventsExecutor

    from eg_ros.nodes.calls import spin_until_done

    context, _, flooding = busy_service
    flooding.clear()  # the server answers only us
    node = rclpy.create_node("steady", context=context)
    client = node.create_client(GetParameterTypes, "busy", qos_profile=SERVICE_QOS)
    assert client.wait_for_service(timeout_sec=10)
    executor = EventsExecutor(context=context)
    executor.add_node(node)

    def calls(count: int) -> None:
        for _ in range(count):
            response, _ = call_until_answered(
                client,
                GetParameterTypes.Request(),
                lambda future, seconds: spin_until_done(executor, future, seconds, 0.05),
                resend_after=5.0,
                deadline=time.monotonic() + 20,
            )
            assert response is not None

    calls(500)  # rclpy's and the allocator's pools fill first
    tracemalloc.start()
    grown = []
    try:
        calls(500)  # and tracemalloc's own
        for _ in range(8):
            before = tracemalloc.get_traced_memory()[0]
            calls(500)
            grown.append(tracemalloc.get_traced_memory()[0] - before)
    finally:
        tracemalloc.stop()
        executor.shutdown()
    assert min(grown) < 4_000, f"bytes kept by each block of 500 calls: {grown}"


def test_a_newcomer_names_the_nodes_that_do_not_answer_it(ros_context, monkeypatch):
    from eg_ros.run.graph_client import unreachable

    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_context.get_domain_id()))
    serving = rclpy.create_node("serving", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(serving)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        started = time.monotonic()
        # "absent" never appears; "serving" answers from its own participant.
        assert unreachable(["serving", "absent"], timeout=5.0) == ["absent"]
        assert time.monotonic() - started >= 5.0  # "absent" was waited for to the end
        assert unreachable(["serving"], timeout=5.0) == []
    finally:
        executor.shutdown()
        serving.destroy_node()


def test_a_process_names_the_ports_it_listens_on_once_they_are_replaced(ros_context):
    import os

    from eg_ros.run.shm_ports import own_ports, replaced_ports

    node = rclpy.create_node("listening", context=ros_context)
    deadline = time.monotonic() + 5.0
    while not (ports := own_ports(os.getpid())) and time.monotonic() < deadline:
        time.sleep(0.05)  # the participant takes its ports' locks as it starts
    assert ports and all(port.exists() for port in ports)
    assert replaced_ports(os.getpid()) == []
    # Another file under the port's name, as a newcomer's: the process still maps the old one.
    ports[0].unlink()
    ports[0].write_bytes(b"")
    try:
        assert replaced_ports(os.getpid()) == [ports[0].name]
    finally:
        ports[0].unlink()
    assert replaced_ports(os.getpid()) == [ports[0].name]  # gone
    node.destroy_node()
