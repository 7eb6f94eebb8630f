"""The nodes' main loop: the executor, spinning until Ctrl-C or shutdown, and the quick exit of
their console scripts."""

from __future__ import annotations

import logging
import os
import sys
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from eg_ros.core.allocator import reuse_freed_memory


#: Seconds: the longest a node goes without noticing that its context was shut down (see spin).
SHUTDOWN_CHECK_PERIOD = 0.25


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
    """A node's console script (or the run's): run ``main`` and end the process with its code,
    without the interpreter's teardown.

    Finalising numba's, llvmlite's and scipy's modules takes a large part of a second, which Ctrl-C
    would wait for. By the time main returns the node has closed its records (destroy_node) and
    shut rclpy down (the run its results files); the streams and logging are flushed here."""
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
