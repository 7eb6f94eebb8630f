"""The nodes' main loop: the executor, spinning until Ctrl-C or shutdown, and the quick exit of
their console scripts."""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from eg_ros.core.allocator import reuse_freed_memory
from eg_ros.stacks import answer_stack_requests


#: Seconds: the longest a node goes without noticing that its context was shut down (see spin).
SHUTDOWN_CHECK_PERIOD = 0.25
#: Seconds a stopping node gives rclpy's teardown (destroying its entities, the context) before
#: it ends without it.
STOP_GRACE = 10.0


def spin(node_factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node and spin it until Ctrl-C or shutdown; the exit code.

    One thread: callbacks that must wait are coroutines awaiting futures (see SequenceGate), so
    nothing blocks the executor and the node's state needs no locks. A node with a
    ``drive(executor)`` method (the explorer) runs it first: a loop that spins the executor while
    it waits for its own requests.

    The executor comes from make_executor()."""
    # Every request allocates and frees MB-sized arrays: see eg_ros.core.allocator.
    reuse_freed_memory()
    answer_stack_requests()  # a stalled run asks where this node waits
    # Not rclpy's signal handlers: their thread shuts the context down under the executor spinning
    # in this one, and EventsExecutor.spin_once then raised "Unable to convert call argument" or
    # crashed the process (SIGSEGV) at a Ctrl-C. A signal here asks; the executor stops between
    # two spins.
    context = rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO).context
    request = stop_when_signalled()
    node, executor = None, None
    code = 1  # what the process ends with should the teardown hang: unknown until set below
    try:
        node = node_factory()
        executor = StopsWhenAsked(make_executor(context), request)
        executor.add_node(node)
        if hasattr(node, "drive"):
            # A script-style node (the explorer) runs its loop in this thread first
            node.drive(executor)
        serve(executor, context)
        code = 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except SystemExit as stop:  # the explorer's end (drive)
        code = exit_code(stop)
        raise
    except Exception as error:
        if not context.ok():
            code = 0
            # The context was shut down under the node being built, by another thread (rclpy
            # then raises "context is invalid" from whatever it was creating): a stop, not a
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
        code = 2
        return 2
    finally:
        # rclpy's teardown under the middleware's threads hangs now and then (in destroy_node,
        # in EventsExecutor's release of the node's entities). What a node records is committed
        # as it goes (its destroy_node only checkpoints), so a stop that takes longer ends anyway.
        watchdog = threading.Timer(STOP_GRACE, end_stuck_stop, (code,))
        watchdog.daemon = True
        watchdog.start()
        # The executor first: it holds the node's entities while it lives, and the last holder
        # destroys them (freed with spin()'s frame, under rclpy's event handlers).
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
    return 0


def end_stuck_stop(code: int) -> None:
    """End the process with ``code``: its rclpy teardown has taken STOP_GRACE s."""
    print(f"rclpy's teardown took over {STOP_GRACE:.0f} s: ending without it", flush=True)
    os._exit(code)


class StopRequest:
    """Set by SIGINT or SIGTERM (Python's handlers run in the main thread, between two bytecodes);
    read between two spins. A second signal stops at once, for a node that does not get to its
    next spin.

    A plain attribute and no lock: a handler runs inside whatever the main thread runs, itself
    included, when signals come close together (a dying run script's parent-death SIGTERM comes
    once for each of its threads that exits). A handler that took a lock, as threading.Event.set
    does, would wait for ever on the lock its interrupted self holds, deaf to every later
    signal."""

    def __init__(self) -> None:
        self.asked = False

    def __call__(self, *_) -> None:  # (signal number, frame)
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True


def stop_when_signalled() -> StopRequest:
    """The stop request that SIGINT and SIGTERM set from now on."""
    request = StopRequest()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request)
    return request


class StopsWhenAsked:
    """``executor``, whose spin_once raises ExternalShutdownException (as rclpy's executors do once
    their context is shut down) after the spin during which ``request`` was set: spin() then
    destroys the node and shuts the context down, in the thread that spins, never under a
    spin."""

    def __init__(self, executor: Executor, request: StopRequest) -> None:
        self.executor, self.request = executor, request

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self.executor.spin_once(timeout_sec=timeout_sec)
        if self.request.asked:
            raise ExternalShutdownException()

    def __getattr__(self, name: str):
        return getattr(self.executor, name)


def exit_code(stop: SystemExit) -> int:
    """The process's exit code for ``stop``, as the interpreter would give it (a message: 1)."""
    return stop.code if isinstance(stop.code, int) else int(stop.code is not None)


def exit_with(main: Callable[[], int]) -> None:
    """A node's console script (or the run's): run ``main`` and end the process with its code,
    without the interpreter's teardown.

    Finalising numba's, llvmlite's and scipy's modules takes a large part of a second, which Ctrl-C
    would wait for. By the time main returns the node has closed its records (destroy_node) and
    shut rclpy down (the run its results files); the streams and logging are flushed here. A
    SystemExit (the explorer's end: ExplorerNode.drive) ends the same way, with its code: through
    the teardown, rclpy's objects were freed in any order, under the threads of the middleware."""
    try:
        code = main()
    except SystemExit as stop:
        code = exit_code(stop)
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
    a signal is acted on between two spins (StopsWhenAsked), as is a context shut down at the C
    level by another thread, which wakes no executor: an executor waiting without a timeout would
    wait for ever."""
    while context.ok():
        executor.spin_once(timeout_sec=SHUTDOWN_CHECK_PERIOD)
