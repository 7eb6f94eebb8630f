"""A run's results come before its optional measures, and a failed measure is named, not fatal."""

from __future__ import annotations

import json

from eg_ros.core.work_bounds import WorkTooLargeError
from eg_ros.run_results import WRITTEN, optional_measure, write_summary


def test_a_failing_measure_is_named_with_its_reason_and_does_not_raise(capsys):
    def refused() -> str:
        raise WorkTooLargeError("a landscape at horizon 9 is too large")

    outcome = optional_measure("learning", refused)
    assert outcome == "failed: WorkTooLargeError: a landscape at horizon 9 is too large"
    assert "the run's learning was not written" in capsys.readouterr().err
    assert optional_measure("bag", lambda: WRITTEN) == WRITTEN


def test_the_summary_is_replaced_whole_and_leaves_no_partial_file(tmp_path):
    write_summary(tmp_path, {"steps": 1, "measures": {}})
    write_summary(tmp_path, {"steps": 2, "measures": {"bag": WRITTEN}})
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 2
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
