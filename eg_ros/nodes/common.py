"""What the four nodes share: message conversions, QoS profiles, parameter helpers and the main
loop."""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from typing import Callable

import numpy as np
import rclpy
from rclpy.exceptions import ParameterException
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid
from rclpy.client import Client
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.task import Future
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from eg_ros.core.allocator import reuse_freed_memory
from eg_ros.core.criteria import GainSettings, draw_predictive
from eg_ros.core.dirichlet import DirichletModel
from eg_ros.core.gridmap import FREE, LAVA, WALL, GridMap, is_map_file, parse_map
from eg_ros.core.ros_map import grid_of_occupancy, occupancy_of_grid_message
from eg_ros.core.rng import Stream, generator
from eg_ros.core.world import GridWorld, Transition, noise_spec
from eg_ros.transition_record import Step
from eg_ros_interfaces.msg import ProbeResult, Transition as TransitionMsg

FRAME = "map"
#: Seconds: the longest a node goes without noticing that its context was shut down (see spin).
SHUTDOWN_CHECK_PERIOD = 0.25
#: Every transition must arrive: reliable, and nothing dropped from history while a reader is slow.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: Grids for RViz and late subscribers: the latest one is kept for whoever joins.
LATCHED_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Every service and service client of the graph. Fast DDS sends each response of a service to
#: every client of it, and each client discards the others' (ros2/rmw_fastrtps#559). With the
#: services default history (KEEP_LAST 10), a client whose process is not scheduled while another
#: client of the same service gets ten answers finds its own answer pushed out of its reader's
#: history: lost, with no error on either side (bench/service_loss.py shows it in two processes). A
#: sample leaves the history once it is taken (reader) or acknowledged (writer), so the depth costs
#: memory only while a reader lags.
SERVICE_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def make_world(
    values: dict, noise: str = "", lava_reset_after: int = 1, seed: int = 0
) -> GridWorld:
    """A GridWorld of parameter ``values`` (world, cell_size and max_free_cells) and ``noise``
    (see :func:`noise_spec`)."""
    return GridWorld.from_preset(
        values["world"],
        noise=noise_spec(noise),
        cell_size=values["cell_size"],
        max_free_cells=values["max_free_cells"],
        lava_reset_after=lava_reset_after,
        seed=seed,
    )


def record_identity(values: dict, names: tuple[str, ...]) -> dict:
    """What a record must match to be resumed: the named parameter values, and the cell size
    where the world is a map file (records of other worlds stay as they were)."""
    identity = {name: values[name] for name in names}
    if is_map_file(values["world"]) or values["map_topic"]:
        identity["cell_size"] = values["cell_size"]
    if values["map_topic"]:
        identity["map_topic"] = values["map_topic"]
    return identity


def transition_to_msg(transition: Transition, stamp: Time) -> TransitionMsg:
    msg = TransitionMsg()
    msg.header.stamp, msg.header.frame_id = stamp, FRAME
    msg.step, msg.state, msg.action = transition.step, transition.state, transition.action
    msg.next_state, msg.reset_to = transition.next_state, transition.reset_to
    msg.try_outs = list(getattr(transition, "try_outs", ()))
    return msg


def transition_from_msg(msg: TransitionMsg) -> Step:
    return Step(
        int(msg.step),
        int(msg.state),
        int(msg.action),
        int(msg.next_state),
        int(msg.reset_to),
        tuple(int(s) for s in msg.try_outs),
    )


def probe_to_msg(samples: np.ndarray, step: int, state: int) -> ProbeResult:
    """(C, n, L) samples as a ProbeResult."""
    msg = ProbeResult()
    msg.step, msg.state = int(step), int(state)
    msg.candidates, msg.samples, msg.length = (int(v) for v in samples.shape)
    msg.next_states = samples.astype(np.uint32).ravel().tolist()
    return msg


def probe_from_msg(msg: ProbeResult) -> np.ndarray:
    """The (C, n, L) samples of a ProbeResult; ValueError if its sizes do not match its data."""
    shape = (int(msg.candidates), int(msg.samples), int(msg.length))
    data = np.asarray(msg.next_states, dtype=np.int64)
    if data.size != shape[0] * shape[1] * shape[2]:
        raise ValueError(
            f"probe holds {data.size} states, but candidates x samples x length = {shape}"
        )
    return data.reshape(shape)


def request_samples(model: DirichletModel, request, settings: GainSettings) -> np.ndarray:
    """(C, n, L) hypothetical samples of a ComputeGains request: drawn from the posterior
    (predictive mode, seeded by the request's seed and step, as the in-process explorer draws them)
    or carried in its probe."""
    if settings.gain_mode == "predictive":
        return draw_predictive(
            model,
            int(request.state),
            settings,
            generator(int(request.seed), Stream.PREDICTIVE, int(request.step)),
        )
    return probe_from_msg(request.probe)


def grid_message(grid: GridMap, values: np.ndarray | None, stamp: Time) -> OccupancyGrid:
    """An OccupancyGrid of the map (``values`` None: walls 100, lava 50, free 0) or of per-state
    values scaled to 0..100 over their range (walls -1). Row 0 of the message is the bottom line of
    the map text."""
    msg = OccupancyGrid()
    msg.header.stamp, msg.header.frame_id = stamp, FRAME
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = grid.width, grid.height
    x, y, yaw = grid.origin
    msg.info.origin.position.x, msg.info.origin.position.y = float(x), float(y)
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = (
        math.sin(yaw / 2.0),
        math.cos(yaw / 2.0),
    )
    cells = np.full((grid.height, grid.width), 100 if values is None else -1, dtype=np.int8)
    if values is None:
        levels = np.where(grid.lava, 50, 0)
    else:
        values = np.asarray(values, dtype=float)
        span = values.max() - values.min()
        levels = np.zeros(len(values)) if span <= 0 else (values - values.min()) / span * 100.0
    cells[grid.cells[:, 1], grid.cells[:, 0]] = np.round(levels).astype(np.int8)
    msg.data = np.flipud(cells).ravel().tolist()
    return msg


def cell_centre(grid: GridMap, state: int) -> tuple[float, float]:
    """(x, y) in metres in the map frame of a state's cell centre (y up, as in the
    OccupancyGrid)."""
    column, row = grid.cells[state]
    u, v = (float(column) + 0.5) * grid.resolution, (
        grid.height - 0.5 - float(row)
    ) * grid.resolution
    x, y, yaw = grid.origin
    return x + u * math.cos(yaw) - v * math.sin(yaw), y + u * math.sin(yaw) + v * math.cos(yaw)


def grid_of_message(msg: OccupancyGrid, name: str) -> GridMap:
    """The GridMap of an OccupancyGrid that :func:`grid_message` made (walls 100, lava 50, free
    0): the same states in the same order, in the message's metric frame."""
    width, height = int(msg.info.width), int(msg.info.height)
    values = np.flipud(np.asarray(msg.data, dtype=np.int8).reshape(height, width))
    text = np.full(values.shape, WALL)
    text[values == 0], text[values == 50] = FREE, LAVA
    grid = parse_map("\n".join("".join(row) for row in text), name, max_free_cells=values.size)
    return grid.placed(msg.info.resolution, pose_of(msg), None)


def pose_of(msg: OccupancyGrid) -> tuple[float, float, float]:
    """(x, y, yaw) of an OccupancyGrid's origin (m, m, rad)."""
    origin = msg.info.origin
    yaw = 2.0 * math.atan2(origin.orientation.z, origin.orientation.w)
    return float(origin.position.x), float(origin.position.y), yaw


def check_live_thresholds(values: dict) -> None:
    """ValueError unless a live map's free_thresh lies below its occupied_thresh."""
    if not values["free_thresh"] < values["occupied_thresh"]:
        raise ValueError(
            f"free_thresh {values['free_thresh']} must be below occupied_thresh"
            f" {values['occupied_thresh']}; lower free_thresh or raise occupied_thresh"
        )


def grid_of_live_map(msg: OccupancyGrid, values: dict, topic: str) -> GridMap:
    """A world's GridMap from a live map (map_server's or SLAM's OccupancyGrid), thresholded and
    grouped into cells like a map file, with the node's parameter ``values``."""
    check_live_thresholds(values)
    data = np.asarray(msg.data, dtype=np.int8).reshape(int(msg.info.height), int(msg.info.width))
    occupancy = occupancy_of_grid_message(data, values["occupied_thresh"], values["free_thresh"])
    return grid_of_occupancy(
        occupancy,
        float(msg.info.resolution),
        pose_of(msg),
        values["cell_size"],
        f"map topic {topic}",
        values["max_free_cells"],
    )


def wait_for_map(node: Node, topic: str, whose: str) -> OccupancyGrid:
    """The first OccupancyGrid on a latched ``topic``, spinning ``node`` alone until it comes and
    saying every 5 s what it waits for."""
    received: list[OccupancyGrid] = []
    subscription = node.create_subscription(OccupancyGrid, topic, received.append, LATCHED_QOS)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    started = said = time.monotonic()
    try:
        while not received:
            executor.spin_once(timeout_sec=0.2)
            if time.monotonic() - said > 5.0:
                said = time.monotonic()
                node.get_logger().info(
                    f"waiting for {whose} on {node.resolve_topic_name(topic)}"
                    f" ({said - started:.0f} s)"
                )
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_subscription(subscription)
    return received[0]


def learn_grid(node: Node) -> GridMap:
    """The world's geometry for a node other than the gridworld: from the gridworld's latched
    ``map``, so that only the gridworld is told the world."""
    return grid_of_message(wait_for_map(node, "map", "the gridworld's map"), "gridworld map")


def spin(node_factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node and spin it until Ctrl-C or shutdown; the exit code.

    One thread: callbacks that must wait are coroutines awaiting futures (see SequenceGate), so
    nothing blocks the executor and the node's state needs no locks. A node with a
    ``drive(executor)`` method (the explorer) runs it first: a loop that spins the executor while
    it waits for its own requests.

    The executor comes from make_executor()."""
    # Every request allocates and frees MB-sized arrays: see eg_ros.core.allocator.
    reuse_freed_memory()
    context = rclpy.init(args=args).context
    node = None
    try:
        node = node_factory()
        executor = make_executor(context)
        executor.add_node(node)
        if hasattr(node, "drive"):
            # A script-style node (the explorer) runs its loop in this thread first
            node.drive(executor)
        serve(executor, context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        if not context.ok():
            # A signal during start-up shut the context down under the node being built (rclpy then
            # raises "context is invalid" from whatever it was creating): that is a stop, not a
            # failure.
            return 0
        if not isinstance(error, (ValueError, TypeError, MemoryError, ParameterException)):
            raise
        # Bad parameters at start (a value out of range, of the wrong type, a map that cannot be
        # used, a horizon too large for memory): say what is wrong and exit non-zero instead of a
        # traceback.
        name = (
            node.get_name()
            if node is not None
            else getattr(node_factory, "__name__", "eg_ros").removesuffix("Node").lower()
        )
        print(f"[{name}] cannot start: {error}", flush=True)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def exit_with(main: Callable[[], int]) -> None:
    """A node's console script: run ``main`` and end the process with its code, without the
    interpreter's teardown.

    Finalising numba's, llvmlite's and scipy's modules takes a large part of a second, which Ctrl-C
    would wait for. By the time main returns the node has closed its records (destroy_node) and
    shut rclpy down; the streams and logging are flushed here."""
    code = main()
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


#: Environment variable choosing the nodes' executor: "events" (the default where rclpy has it) or
#: "single".
EXECUTOR_VARIABLE = "EG_ROS_EXECUTOR"


def make_executor(context: Context) -> Executor:
    """rclpy's EventsExecutor where it exists, else (or with EG_ROS_EXECUTOR=single) the
    SingleThreadedExecutor.

    The SingleThreadedExecutor rebuilds its wait set in Python for every callback, a large share of
    each node's CPU (compare with bench/benchmark_graph_floor.py --executor single / events).
    EventsExecutor is experimental in rclpy (ROS 2 distributions before Kilted may lack it), hence
    the switch. Every wait on it must have a timeout: see serve()."""
    choice = os.environ.get(EXECUTOR_VARIABLE, "events").strip().lower()
    if choice not in ("events", "single"):
        raise ValueError(f"{EXECUTOR_VARIABLE}={choice!r}: use 'events' or 'single'")
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def serve(executor: Executor, context: Context) -> None:
    """Run callbacks until ``context`` is shut down, looking at it at least every
    SHUTDOWN_CHECK_PERIOD.

    Two reasons for the slices. EventsExecutor.spin() (rclpy 9.1.2) never serves: it takes a whole
    core inside clock_gettime and answers no request, while spin_once() with a timeout works. And
    rclpy's signal handler shuts contexts down at the C level, which wakes no executor: an executor
    waiting without a timeout would wait for ever after SIGTERM (3 SIGTERMs in 390 hung the
    gridworld on a loaded machine)."""
    while context.ok():
        executor.spin_once(timeout_sec=SHUTDOWN_CHECK_PERIOD)


class CallTimes:
    """The latency of every service call a client made: (service, seconds, sends) rows."""

    def __init__(self) -> None:
        self.rows: list[tuple[str, float, int]] = []

    def add(self, service: str, seconds: float, sends: int) -> None:
        self.rows.append((service, seconds, sends))

    def summary(self) -> str:
        """One line: calls, resent calls, and the 50th, 99th and 100th percentiles of the latency
        in ms."""
        if not self.rows:
            return "no service calls"
        seconds = np.array([row[1] for row in self.rows])
        p50, p99, worst = np.percentile(seconds, [50, 99, 100]) * 1e3
        resent = sum(row[2] > 1 for row in self.rows)
        return (
            f"{len(self.rows)} service calls, {resent} resent; latency p50 {p50:.1f} ms, p99"
            f" {p99:.1f} ms, max {worst:.1f} ms"
        )

    def write(self, path: str) -> None:
        """The rows as CSV (service, seconds, sends), in one rename: a reader never sees half a
        file."""
        partial = f"{path}.partial"
        with open(partial, "w") as handle:
            handle.write("service,seconds,sends\n")
            handle.writelines(
                f"{name},{seconds:.6f},{sends}\n" for name, seconds, sends in self.rows
            )
        os.replace(partial, path)


def call_until_answered(
    client: Client,
    request,
    spin: Callable[[Future, float], None],
    resend_after: float,
    deadline: float,
    alive: Callable[[], bool] = lambda: True,
):
    """Send ``request`` and spin until any copy of it is answered; (response or None, sends).

    The request is sent again each time ``resend_after`` seconds (doubling per send) pass without
    an answer, until the monotonic ``deadline`` or until ``alive()`` turns false. Only for
    idempotent requests: every request of this graph is (a step is executed once; gains and probes
    are functions of step and sequence). Earlier copies stay pending, so a slow answer is still
    taken; a lost one costs ``resend_after``."""
    answered = Future()
    futures: list[Future] = []

    def settle(future: Future) -> None:
        if not answered.done() and future.result() is not None:
            answered.set_result(future.result())

    wait = resend_after
    try:
        while True:
            future = client.call_async(request)
            future.add_done_callback(settle)
            futures.append(future)
            resend_at = min(time.monotonic() + wait, deadline)
            while not answered.done() and (left := resend_at - time.monotonic()) > 0 and alive():
                spin(answered, min(left, SHUTDOWN_CHECK_PERIOD))
            if answered.done() or time.monotonic() >= deadline or not alive():
                return answered.result() if answered.done() else None, len(futures)
            wait *= 2
    finally:
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)


class SequenceGate:
    """How many transitions a node has applied, and futures for callers waiting to see a given
    number.

    Waits expire through ``expire()``, which the node calls from one periodic timer: creating and
    destroying timers per request (or inside their own callbacks) left rclpy's executor unable to
    dispatch services."""

    def __init__(self, value: int = 0) -> None:
        self.value = value
        self._waiting: list[tuple[int, float, Future]] = []

    def set(self, value: int) -> None:
        self.value = value
        self._settle(time.monotonic())

    def expire(self) -> None:
        self._settle(time.monotonic())

    def _settle(self, now: float) -> None:
        still = []
        for target, deadline, future in self._waiting:
            if future.done():
                continue
            if target <= self.value:
                future.set_result(True)
            elif now >= deadline:
                future.set_result(False)
            else:
                still.append((target, deadline, future))
        self._waiting = still

    async def reached(self, target: int, timeout: float) -> bool:
        """Wait until ``value >= target`` or about ``timeout`` seconds pass, without blocking the
        executor."""
        if self.value >= target:
            return True
        future = Future()
        self._waiting.append((target, time.monotonic() + timeout, future))
        return bool(await future)
