"""Service calls that survive lost answers: resending idempotent requests, and the latency of
every call."""

from __future__ import annotations

import os
import time
from array import array
from typing import Callable

import numpy as np
from rclpy.client import Client
from rclpy.executors import Executor
from rclpy.task import Future

from eg_ros.nodes.executor import SHUTDOWN_CHECK_PERIOD


class Latencies:
    """Durations in log-spaced bins (BINS_PER_DECADE per factor of ten, from 1 us to 1000 s):
    their count, percentiles to a few percent and their maximum, in memory that does not grow
    with a run's length."""

    BINS_PER_DECADE = 100
    LOW, DECADES = 1e-6, 9

    def __init__(self) -> None:
        self.counts = np.zeros(self.BINS_PER_DECADE * self.DECADES + 2, dtype=np.int64)
        self.count, self.largest = 0, 0.0

    def add(self, seconds: float) -> None:
        position = np.log10(max(seconds, self.LOW) / self.LOW) * self.BINS_PER_DECADE
        self.counts[min(int(position) + 1, len(self.counts) - 1)] += 1
        self.count += 1
        self.largest = max(self.largest, seconds)

    def percentile(self, q: float) -> float:
        """Percentile ``q`` (0-100) in s: the upper edge of its bin (the maximum for 100)."""
        if not self.count:
            return float("nan")
        if q >= 100:
            return self.largest
        k = int(np.searchsorted(np.cumsum(self.counts), q / 100 * self.count, side="left"))
        return min(self.LOW * 10 ** (k / self.BINS_PER_DECADE), self.largest)


class CallTimes:
    """The latency of every service call a client made: their distribution (Latencies), and with
    ``keep_rows`` each call's (service, seconds, sends) row, for a CSV."""

    def __init__(self, keep_rows: bool = False) -> None:
        self.latencies = Latencies()
        self.resent = 0
        self.keep_rows = keep_rows
        # Rows in typed arrays, about 13 bytes a call: as tuples they took about 100, and a soak
        # asking for its call log then grew the explorer by 10 MiB in 45,000 calls.
        self._services: list[str] = []
        self._service_of = array("H")
        self._seconds = array("d")
        self._sends = array("H")

    def add(self, service: str, seconds: float, sends: int) -> None:
        self.latencies.add(seconds)
        self.resent += int(sends > 1)
        if self.keep_rows:
            if service not in self._services:
                self._services.append(service)
            self._service_of.append(self._services.index(service))
            self._seconds.append(seconds)
            self._sends.append(min(sends, 0xFFFF))

    @property
    def rows(self) -> list[tuple[str, float, int]]:
        """Every call's (service, seconds, sends), in order (empty without ``keep_rows``)."""
        return [
            (self._services[k], seconds, sends)
            for k, seconds, sends in zip(self._service_of, self._seconds, self._sends)
        ]

    def summary(self) -> str:
        """One line: calls, resent calls, and the 50th, 99th and 100th percentiles of the latency
        in ms."""
        if not self.latencies.count:
            return "no service calls"
        p50, p99, worst = (self.latencies.percentile(q) * 1e3 for q in (50, 99, 100))
        return (
            f"{self.latencies.count} service calls, {self.resent} resent; latency p50"
            f" {p50:.1f} ms, p99 {p99:.1f} ms, max {worst:.1f} ms"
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


def spin_until_done(executor: Executor, future: Future, seconds: float, slice_: float) -> None:
    """Serve ``executor``'s callbacks until ``future`` is done or ``seconds`` have passed, in
    spin_once slices of ``slice_`` s (always the same: see ExplorerNode._spin_for).

    Not spin_until_future_complete: rclpy's EventsExecutor keeps about 25 bytes of every future it
    spins until complete, and an explorer making two calls a step grew without end."""
    deadline = time.monotonic() + seconds
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=slice_)


def call_until_answered(
    client: Client,
    request,
    spin: Callable[[Future, float], None],
    resend_after: float,
    deadline: float,
    alive: Callable[[], bool] = lambda: True,
    servers: Callable[[], int] = lambda: 1,
):
    """Send ``request`` and spin until any copy of it is answered; (response or None, sends).

    The request is sent again each time ``resend_after`` seconds (doubling per send) pass without
    an answer, until the monotonic ``deadline`` or until ``alive()`` turns false. It is also sent
    again at once, and the wait starts from ``resend_after`` again, when the number of servers
    ``servers()`` changes: a respawned server appears beside its dead predecessor (which the graph
    still lists), and the copies sent before it appeared never reach it. Only for idempotent
    requests: every request of this graph is (a step is executed once; gains and probes are
    functions of step and sequence). Earlier copies stay pending, so a slow answer is still taken;
    a lost one costs ``resend_after``."""
    answered = Future()
    futures: list[Future] = []

    def settle(future: Future) -> None:
        if not answered.done() and future.result() is not None:
            answered.set_result(future.result())

    wait = resend_after
    try:
        while True:
            seen = servers()
            future = client.call_async(request)
            future.add_done_callback(settle)
            futures.append(future)
            resend_at = min(time.monotonic() + wait, deadline)
            changed = False
            while not answered.done() and (left := resend_at - time.monotonic()) > 0 and alive():
                spin(answered, min(left, SHUTDOWN_CHECK_PERIOD))
                if not answered.done() and servers() != seen:
                    changed = True
                    break
            if answered.done() or time.monotonic() >= deadline or not alive():
                return answered.result() if answered.done() else None, len(futures)
            wait = resend_after if changed else wait * 2
    finally:
        for future in futures:
            if not future.done():
                client.remove_pending_request(future)
