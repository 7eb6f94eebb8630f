"""Service calls that survive lost answers: resending idempotent requests, and the latency of
every call."""

from __future__ import annotations

import os
import time
from typing import Callable

import numpy as np
from rclpy.client import Client
from rclpy.task import Future

from eg_ros.nodes.executor import SHUTDOWN_CHECK_PERIOD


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
