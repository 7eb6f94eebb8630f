"""A node stops whenever it is asked to: on SIGINT or SIGTERM, while it waits for work, or when its
context is shut down under it, half-way through being built.

The nodes take SIGINT and SIGTERM themselves (``eg_ros.nodes.executor.stop_when_signalled``):
rclpy's own handler runs in a thread of its own and shuts every context down at the C level under
the executor spinning in the main thread. That calls no Python on-shutdown callback and so wakes no
executor, and rclpy's EventsExecutor.spin_once sometimes failed under it. The tests with
``shut_down()`` do what that thread does, to a node run by ``eg_ros.nodes.executor.spin`` in a
process of its own: a context can still be shut down by another thread of a node's process."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")

from eg_ros.nodes.executor import (  # noqa: E402
    EXECUTOR_VARIABLE,
    make_executor,
    SHUTDOWN_CHECK_PERIOD,
)
from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402

pytestmark = pytest.mark.process

# The C-level shutdown that rclpy's signal thread makes: the context's own handle, not
# Context.shutdown() (which would also run the on-shutdown callbacks and wake the executor, hiding
# the fault).
SHUT_DOWN_AS_THE_SIGNAL_THREAD_DOES = "rclpy.get_default_context().handle.shutdown()"


@pytest.fixture(params=["events", "single"])
def env(request, monkeypatch):
    """Each test runs under both executors make_executor() can choose."""
    monkeypatch.setenv(EXECUTOR_VARIABLE, request.param)
    domain, lock = claim_domain_id(None)
    yield node_environment(domain)
    lock.close()


def run_spin(env, node_factory_source: str) -> tuple[subprocess.CompletedProcess, float]:
    """Run spin(make_node) in a fresh process; its result and how long spin took after the shutdown
    (s)."""
    script = textwrap.dedent("""
        import threading, time
        import rclpy
        from rclpy.node import Node
        from std_msgs.msg import String
        from eg_ros.nodes.executor import spin
        shut_down_at = []
        def shut_down():
            shut_down_at.append(time.monotonic())
            {shutdown}
        {factory}
        code = spin(make_node)
        print(f"spin returned {{code}} "
              f"{{time.monotonic() - shut_down_at[0]:.3f}} s after the shutdown")
        raise SystemExit(code)
    """).format(
        shutdown=SHUT_DOWN_AS_THE_SIGNAL_THREAD_DOES, factory=textwrap.dedent(node_factory_source)
    )
    result = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60
    )
    last = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else ""
    after = float(last.split()[3]) if last.startswith("spin returned") else float("nan")
    return result, after


def test_a_node_waiting_for_work_stops_soon_after_its_context_is_shut_down_under_it(env):
    # A node with nothing to do: its executor waits with no timeout. The shutdown comes from
    # another thread and wakes nothing; before spin() bounded that wait, the process never ended
    # (the test timed out).
    result, after = run_spin(
        env,
        """
        def make_node():
            node = Node("idle")
            threading.Timer(1.0, shut_down).start()
            return node
    """,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert after < SHUTDOWN_CHECK_PERIOD + 1.0, result.stdout
    assert "Traceback" not in result.stderr, result.stderr


def test_a_node_whose_context_is_shut_down_while_it_is_built_stops_without_a_traceback(env):
    # Half-way through building: the next entity it creates fails with "context is invalid". That
    # is a stop (exit 0, as for a signal at any other time), not a crash with a traceback and exit
    # 1.
    result, _ = run_spin(
        env,
        """
        def make_node():
            node = Node("half_built")
            shut_down()
            node.create_publisher(String, "never", 10)
            return node
    """,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "spin returned 0" in result.stdout
    assert "Traceback" not in result.stderr, result.stderr


BUSY_NODE = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from std_msgs.msg import String
    from eg_ros.nodes.executor import spin

    class Busy(Node):
        def __init__(self):
            super().__init__("busy")
            pub = self.create_publisher(String, "chatter", 10)
            self.create_subscription(String, "chatter", self.heard, 10)
            self.create_timer(0.001, lambda: pub.publish(String(data="x")))
            self.heard_any = False

        def heard(self, msg):
            if not self.heard_any:
                self.heard_any = True
                print("serving", flush=True)
            if sys.argv[1] == "stuck":
                while True:  # a callback that never returns to the executor
                    time.sleep(0.01)

        def destroy_node(self):
            # How many nodes its executor still holds: it must let go of them first.
            print("destroyed", len(self.executor.get_nodes()), flush=True)
            super().destroy_node()

    code = spin(Busy)
    print(f"spin returned {code}", flush=True)
    raise SystemExit(code)
""")


def signalled(env, signals: list[int], behaviour: str = "serving"):
    """Start BUSY_NODE, send ``signals`` 0.5 s apart once it serves; (exit code, output, seconds
    from the first signal to the exit)."""
    process = subprocess.Popen(
        [sys.executable, "-c", BUSY_NODE, behaviour],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert process.stdout.readline().strip() == "serving", process.stdout.read()
        started = time.monotonic()
        for signum in signals:
            time.sleep(0.5)
            process.send_signal(signum)
        code = process.wait(timeout=30)
        return code, process.stdout.read(), time.monotonic() - started - 0.5
    finally:
        process.kill()
        process.wait()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_busy_node_stops_at_a_signal_between_two_spins_and_is_destroyed(env, signum):
    code, output, seconds = signalled(env, [signum])
    assert code == 0, output
    assert output.split() == ["destroyed", "0", "spin", "returned", "0"], output
    assert seconds < SHUTDOWN_CHECK_PERIOD + 2.0, seconds


def test_a_second_signal_stops_a_node_whose_callback_never_returns(env):
    code, output, _ = signalled(env, [signal.SIGINT, signal.SIGINT], "stuck")
    assert code == 0 and "destroyed" in output and "spin returned 0" in output, output
    assert "Traceback" not in output, output


def test_a_stop_whose_teardown_hangs_ends_after_the_grace_with_the_stops_code(env):
    # rclpy's teardown hung now and then in destroy_node; the records are closed before it.
    result, _ = run_spin(
        env,
        """
        import eg_ros.nodes.executor
        eg_ros.nodes.executor.STOP_GRACE = 1.0

        class Stuck(Node):
            def destroy_node(self):
                print("records closed", flush=True)
                time.sleep(600)

        def make_node():
            node = Stuck("stuck")
            threading.Timer(0.5, shut_down).start()
            return node
    """,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.split("\n")[:2] == [
        "records closed", "rclpy's teardown took over 1 s: ending without it"
    ], result.stdout


def test_a_node_ending_by_system_exit_takes_the_quick_exit_with_its_code():
    # The explorer's drive() ends with SystemExit: past exit_with, the interpreter's teardown freed
    # rclpy's objects in any order (and ran every atexit handler, numba's among them).
    script = textwrap.dedent("""
        import atexit
        from eg_ros.nodes.executor import exit_with
        atexit.register(lambda: print("teardown", flush=True))
        def main():
            print("main", flush=True)
            raise SystemExit(3)
        exit_with(main)
    """)
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert (result.returncode, result.stdout.split()) == (3, ["main"]), result


def test_the_executor_is_chosen_by_the_environment_and_a_bad_choice_is_named(monkeypatch):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    try:
        monkeypatch.delenv(EXECUTOR_VARIABLE, raising=False)
        # A factory, not a class
        assert isinstance(make_executor(context), type(EventsExecutor(context=context)))
        monkeypatch.setenv(EXECUTOR_VARIABLE, "single")
        assert isinstance(make_executor(context), SingleThreadedExecutor)
        monkeypatch.setenv(EXECUTOR_VARIABLE, "multi")
        with pytest.raises(ValueError, match="EG_ROS_EXECUTOR='multi': use 'events' or 'single'"):
            make_executor(context)
    finally:
        rclpy.shutdown(context=context)


# A second SIGTERM at the n-th line the stop handler runs (its callees' lines too), raised from a
# trace function: Python runs the nested handler right there, as when signals come close together.
SIGNAL_INSIDE_THE_HANDLER = textwrap.dedent(
    """
    import signal, sys
    from eg_ros.nodes.executor import stop_when_signalled

    request = stop_when_signalled()
    target, lines, depth = int(sys.argv[1]), [0], [0]

    def inside(frame, event, arg):
        if event == "line":
            lines[0] += 1
            if lines[0] == target:
                signal.raise_signal(signal.SIGTERM)
        elif event == "return":
            depth[0] -= 1
        return inside

    def calls(frame, event, arg):
        if event == "call" and (depth[0] or frame.f_code.co_name == "__call__"):
            depth[0] += 1
            return inside

    sys.settrace(calls)
    try:
        signal.raise_signal(signal.SIGTERM)
        sys.settrace(None)
        print("asked" if request.asked else "not asked", lines[0])
    except KeyboardInterrupt:
        sys.settrace(None)
        print("stopped at once", lines[0])
    """
)


def test_a_signal_inside_the_stop_handler_still_stops_the_node():
    # Every line of the handler in turn, until a run's handler ran fewer lines than the target. A
    # handler that set a threading.Event hangs here: the second, inside Event.set, waits for ever
    # on the lock the first has taken.
    target, seen = 1, []
    while True:
        try:
            done = subprocess.run(
                [sys.executable, "-c", SIGNAL_INSIDE_THE_HANDLER, str(target)],
                capture_output=True, text=True, timeout=20,
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"a signal at line {target} of the stop handler left the process hanging"
            ) from None
        said, lines = done.stdout.rsplit(maxsplit=1)
        assert done.returncode == 0 and said in ("asked", "stopped at once"), done.stderr
        seen.append(said)
        if int(lines) < target:  # no line left to interrupt
            break
        target += 1
    assert "stopped at once" in seen, seen  # the second signal was taken at least once
