"""The explorer's goals: what it explores for, and what it says on ``explore/status``.

A goal is an ``explore`` action goal, or the start-up goal the explorer gives itself from its
``steps`` parameter. One runs at a time; a newer goal preempts it at the next step boundary (as
nav2's action servers do), and the world and the model keep everything from one goal to the
next."""

from __future__ import annotations

from dataclasses import dataclass, field

from rclpy.action.server import ServerGoalHandle
from rclpy.task import Future

from eg_ros_interfaces.action import Explore

#: The values of ``explore/status`` (m-explore-ros2's, where they fit): a goal starts, may pause
#: and resume, and ends complete (its steps ran), idle (cancelled or preempted) or failed.
STARTED, PAUSED, RESUMED = "exploration_started", "exploration_paused", "exploration_resumed"
COMPLETE, IDLE, FAILED = "exploration_complete", "idle", "failed"
#: The largest step count a record holds (SQLite's integers): no goal may take the world past it.
MAX_STEP = 2**63 - 1


@dataclass
class Goal:
    """One goal: its action handle (None for the start-up goal), the world's step it started at,
    the step it ends at (None: until cancelled) and the future its action waits on."""

    handle: ServerGoalHandle | None
    steps: int
    criterion: str = ""
    first_step: int = -1  # set when it starts
    preempted: bool = False
    done: Future = field(default_factory=Future)

    @property
    def end(self) -> int | None:
        return None if self.steps == 0 else self.first_step + self.steps

    def steps_done(self, step: int) -> int:
        return max(0, step - self.first_step)

    def reached(self, step: int) -> bool:
        return self.end is not None and step >= self.end

    def stop_requested(self) -> bool:
        """Cancelled (by its client) or preempted (by a newer goal)."""
        return self.preempted or (self.handle is not None and self.handle.is_cancel_requested)

    def finish(self, status: int, step: int, coverage: float, message: str) -> None:
        """End the goal: its action's terminal state, then its result to the waiting client."""
        result = Explore.Result(
            status=status, steps_done=self.steps_done(step), coverage=coverage, message=message
        )
        if self.handle is not None and self.handle.is_active:
            if status == Explore.Result.SUCCEEDED:
                self.handle.succeed()
            elif self.handle.is_cancel_requested:
                self.handle.canceled()
            else:
                self.handle.abort()  # preempted or failed
        if not self.done.done():
            self.done.set_result(result)


def goal_problem(steps: int, step: int) -> str:
    """Why a goal of ``steps`` steps cannot run from world step ``step`` ('' if it can)."""
    if steps > MAX_STEP - step:
        return (
            f"steps {steps} would take the world past step {MAX_STEP} (the largest a record"
            " holds); give fewer steps, or 0 to explore until cancelled"
        )
    return ""
