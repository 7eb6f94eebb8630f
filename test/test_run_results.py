"""A run's results come before its optional measures, and a failed measure is named, not fatal."""

from __future__ import annotations

import json

from eg_ros.core.work_bounds import WorkTooLargeError
from eg_ros.run.results import WRITTEN, optional_measure, write_summary
from eg_ros.run.summary import RunSummary, RunTiming


def summary(steps: int, **measures: str) -> RunSummary:
    timing = RunTiming(1, 2.0, 1.5, steps / 1.5, steps / 1.4, {"p50": 1.0, "p99": 2.0, "max": 3.0})
    return RunSummary(
        steps, "open_room", "eg", 3, "action", 0, 0, 0, 81, 81, steps, 10 * steps, steps,
        timing, {}, {}, measures=measures,
    )  # fmt: skip


def test_a_failing_measure_is_named_with_its_reason_and_does_not_raise(capsys):
    def refused() -> str:
        raise WorkTooLargeError("a landscape at horizon 9 is too large")

    outcome = optional_measure("learning", refused)
    assert outcome == "failed: WorkTooLargeError: a landscape at horizon 9 is too large"
    assert "the run's learning was not written" in capsys.readouterr().err
    assert optional_measure("bag", lambda: WRITTEN) == WRITTEN


def test_the_summary_is_replaced_whole_and_leaves_no_partial_file(tmp_path):
    write_summary(tmp_path, summary(1))
    write_summary(tmp_path, summary(2, bag=WRITTEN))
    written = json.loads((tmp_path / "summary.json").read_text())
    assert (written["steps"], written["measures"]) == (2, {"bag": WRITTEN})
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_the_summary_file_keeps_its_keys_and_names_the_core_comparison_only_where_it_ran():
    values = summary(5).as_json()
    assert values["seconds_exploring"] == 1.5 and values["step_ms"]["p50"] == 1.0
    assert "timing" not in values and "graph_equals_core" not in values
    compared = summary(5)
    compared.graph_equals_core, compared.core_seconds = True, 0.2
    assert compared.as_json()["graph_equals_core"] is True
