"""The graph under CPU contention: with a core kept busy, every service call the explorer and the
run script make is answered within the bound, and no step is lost or executed twice. Real
processes, loopback only, a domain of its own; the long form is bench/benchmark_load.py."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")

from cpu_load import CALL_BOUND, stress  # noqa: E402

pytestmark = pytest.mark.process


def test_every_service_call_is_answered_within_the_bound_with_a_core_kept_busy(tmp_path):
    steps = 1000
    result = stress(tmp_path, busy=1, steps=steps, swap_every=0.5)
    print(result.table())
    callers = result.by_caller()
    assert set(callers) == {"explorer", "script"}
    assert len(callers["explorer"]) >= 2 * steps and len(callers["script"]) >= 20
    script_services = {row[1] for row in result.calls if row[0] == "script"}
    assert {
        "model/compute_gains",
        "empowerment/compute_gains",
        "gridworld/transitions",
        "model/snapshot",
    } <= script_services
    assert result.worst()[2] <= CALL_BOUND, result.worst()
    assert result.executed_steps == result.model_transitions == steps
