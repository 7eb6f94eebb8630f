"""The sequence gate: how many transitions a node has applied, and bounded waits for a given
number."""

from __future__ import annotations

import time

from rclpy.task import Future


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

    def awaited(self) -> int:
        """The largest value a caller still waits for (``value`` if none waits)."""
        return max(
            (target for target, _, future in self._waiting if not future.done()),
            default=self.value,
        )

    async def reached(self, target: int, timeout: float) -> bool:
        """Wait until ``value >= target`` or about ``timeout`` seconds pass, without blocking the
        executor."""
        if self.value >= target:
            return True
        future = Future()
        self._waiting.append((target, time.monotonic() + timeout, future))
        return bool(await future)
