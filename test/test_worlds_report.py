"""The learning study's report: both update readings side by side, every cell against random with
its sd and a BH-adjusted mark either way, identical explorers merged, and its findings."""

from __future__ import annotations

import re

from eg_ros.reproduction import worlds_report
from eg_ros.reproduction.runner import run_all


def test_the_report_tables_both_readings_against_random_with_sd_marks_and_findings(tmp_path):
    # The deterministic lake: its readings are one run (the tables still both appear), and its
    # criteria take the same actions often enough to merge rows.
    envs = worlds_report.select(["FrozenLake 4x4"])
    specs = worlds_report.specifications(envs, runs=2, steps=60)
    assert {s.settings["update"] for s in specs} == set(worlds_report.UPDATES)
    records = run_all(specs, tmp_path / "cache", workers=1)
    setup = {"runs": 2, "steps": 60, "core_version": "test", "cpu_seconds": 1.0}
    worlds_report.write(tmp_path / "report", envs, records, setup)
    report = (tmp_path / "report" / "REPORT.md").read_text()
    for update in worlds_report.UPDATES:
        assert f"### update `{update}`" in report
        assert (tmp_path / "report" / f"learning_{update}.png").is_file()
    # Every explorer's cell has its sd, and the null's row no difference from itself.
    rows = [line for line in report.splitlines() if line.startswith("| EG T=1")]
    assert len(rows) == 2 and all(" ± " in row for row in rows)
    assert "Benjamini-Hochberg-adjusted over the cells of its table" in report
    findings = report.split("## Findings")[1].split("![")[0]
    assert len([line for line in findings.splitlines() if line.startswith("- ")]) == 5
    assert "trap state(s)" in report
    # In the deterministic lake with every explorer learning 10 try-outs, some criteria take the
    # same actions: such rows are merged, and named together.
    merged = worlds_report.merged_labels(records, envs[0], "fresh_try_outs")
    named = [" = ".join(group) for group in merged if len(group) > 1]
    assert all(re.search(rf"\| {re.escape(name)} \|", report) for name in named)
    assert sum(map(len, merged)) == len(worlds_report.EXPLORERS)
