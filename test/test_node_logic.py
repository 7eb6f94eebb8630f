"""Node logic without a graph: the sequence gate, the run's progress display, lava-entry
counting."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from eg_ros.core.world import GridWorld
from eg_ros.run.progress import Progress


def step(coroutine):
    """Run a coroutine until it suspends or finishes; returns (finished, result)."""
    try:
        coroutine.send(None)
    except StopIteration as stop:
        return True, stop.value
    return False, None


def test_the_sequence_gate_releases_a_waiter_when_reached_and_times_out_otherwise():
    pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")
    from eg_ros.nodes.gate import SequenceGate
    gate = SequenceGate()
    assert step(gate.reached(0, 1.0)) == (True, True)  # already there: no wait at all
    waiting, expiring = gate.reached(3, 10.0), gate.reached(9, 0.0)
    assert step(waiting) == (False, None) and step(expiring) == (False, None)
    assert gate.awaited() == 9
    gate.set(2)  # not yet 3; the zero timeout has run out
    futures = [future for _, _, future in gate._waiting]
    assert len(futures) == 1 and not futures[0].done() and gate.awaited() == 3
    gate.set(3)
    assert futures[0].result() is True and gate._waiting == [] and gate.awaited() == 3
    late = gate.reached(5, 0.05)
    step(late)
    time.sleep(0.06)
    gate.expire()
    assert gate._waiting == []


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_live_bar_on_a_terminal_and_plain_lines_elsewhere():
    log = io.StringIO()
    progress = Progress(1000, log, plain_every=3600)
    for done in range(0, 1001, 100):
        progress.update(done)
    progress.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) == 1 and "1000/1000" in lines[0]
    often = io.StringIO()
    progress = Progress(10, often, plain_every=0.0)
    for done in range(1, 11):
        progress.update(done)
    progress.close()
    assert len(often.getvalue().splitlines()) == 11  # one per update, one at the end
    terminal = Terminal()
    bar = Progress(500, terminal)
    bar.update(250)
    bar.close()
    assert "\r" in terminal.getvalue() and "250/500" in terminal.getvalue()


def test_lava_entries_count_steps_into_lava_from_outside_for_single_steps_and_arrays():
    shape = GridWorld.from_preset("lava_room").shape
    lava, safe = int(np.flatnonzero(shape.traps)[0]), int(np.flatnonzero(~shape.traps)[0])
    assert shape.trap_entries(safe, lava) == 1
    assert shape.trap_entries(lava, lava) == 0 and shape.trap_entries(lava, safe) == 0
    states, next_states = np.array([safe, lava, safe, safe]), np.array([lava, lava, safe, lava])
    assert shape.trap_entries(states, next_states) == 2
    assert shape.trap_entries(states, next_states) == sum(
        shape.trap_entries(s, n) for s, n in zip(states, next_states))


def test_every_service_callback_answers_with_a_typed_status_and_keeps_serving():
    pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")
    from eg_ros.nodes.answers import RetryLater, answers
    from eg_ros_interfaces.srv import ComputeGains, Execute

    class Logger:
        def __init__(self):
            self.lines = []

        def warning(self, text):
            self.lines.append(("warning", text))

        def error(self, text):
            self.lines.append(("error", text))

    class Node:
        def __init__(self):
            self.logger = Logger()

        def get_logger(self):
            return self.logger

        @answers("execute")
        def execute(self, request, response):
            if request.action == 9:
                raise ValueError("action index 9 out of range")
            if request.action == 8:
                raise KeyError("a bug")
            response.message = "done"
            return response

        @answers("compute_gains")
        async def compute_gains(self, request, response):
            raise RetryLater("still waiting after 1 s")

    node = Node()
    answer = node.execute(Execute.Request(action=1), Execute.Response())
    assert (answer.success, answer.status, answer.message) == (True, answer.OK, "done")
    refused = node.execute(Execute.Request(action=9), Execute.Response())
    assert (refused.success, refused.status) == (False, refused.REFUSED)
    assert refused.message == "action index 9 out of range"
    broken = node.execute(Execute.Request(action=8), Execute.Response())
    assert broken.status == broken.REFUSED
    assert broken.message.startswith("internal error: KeyError")
    assert [level for level, _ in node.logger.lines] == ["warning", "error"]
    assert "Traceback" in node.logger.lines[1][1]
    finished, later = step(node.compute_gains(ComputeGains.Request(), ComputeGains.Response()))
    assert finished and (later.success, later.status) == (False, later.RETRY_LATER)
    assert later.message == "still waiting after 1 s"


def test_every_cell_kind_survives_the_map_topic_encoding():
    pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")
    from builtin_interfaces.msg import Time

    from eg_ros.core.gridmap import FREE, LAVA, START, WALL, parse_map
    from eg_ros.nodes.messages import MAP_VALUES, grid_message, grid_of_message

    text = "\n".join(["#####", "#S.L#", "#.#.#", "#L..#", "#####"])
    assert {WALL, FREE, LAVA, START} <= set(text)
    grid = parse_map(text, "every kind").placed(0.5, (1.0, -2.0, 0.3), None)
    msg = grid_message(grid, None, Time())
    assert set(msg.data) == set(MAP_VALUES.values())
    decoded = grid_of_message(msg, "decoded")
    # The same states in the same order, lava where it was, walls where they were, in the same
    # metric frame; the start is a free cell to every node but the gridworld.
    assert np.array_equal(decoded.cells, grid.cells)
    assert np.array_equal(decoded.lava, grid.lava) and grid.lava.sum() == 2
    assert decoded.rows == tuple(row.replace(START, FREE) for row in grid.rows)
    assert decoded.resolution == grid.resolution
    assert np.allclose(decoded.origin, grid.origin)


def test_call_rows_come_back_in_order_and_as_the_csv_of_the_call_log(tmp_path):
    from eg_ros.nodes.calls import CallTimes

    calls, quiet = CallTimes(keep_rows=True), CallTimes()
    added = [("execute", 0.0021, 1), ("empowerment/compute_gains", 0.0134, 3), ("execute", 1.5, 1)]
    for row in added:
        calls.add(*row)
        quiet.add(*row)
    assert calls.rows == added and quiet.rows == []
    assert calls.resent == quiet.resent == 1 and quiet.latencies.count == 3
    calls.write(str(tmp_path / "calls.csv"))
    assert (tmp_path / "calls.csv").read_text().splitlines() == [
        "service,seconds,sends",
        "execute,0.002100,1",
        "empowerment/compute_gains,0.013400,3",
        "execute,1.500000,1",
    ]


def test_latencies_give_percentiles_within_their_bins_in_fixed_memory():
    from eg_ros.nodes.calls import Latencies

    latencies = Latencies()
    rng = np.random.default_rng(3)
    seconds = rng.lognormal(np.log(2e-3), 0.7, 20_000)
    for value in seconds:
        latencies.add(value)
    assert latencies.count == 20_000 and latencies.percentile(100) == seconds.max()
    for q in (50, 90, 99):
        exact = np.percentile(seconds, q)
        # The upper edge of the percentile's bin: at most one bin (2.3 %) above it.
        assert exact <= latencies.percentile(q) * (1 + 1e-12) <= exact * 10 ** (2 / 100)
    assert latencies.counts.nbytes < 8 * 1000
    assert np.isnan(Latencies().percentile(50))
