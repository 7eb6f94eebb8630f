"""Sweeps on a Dask cluster: the same cached jobs, the same report as the local process pool."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

distributed = pytest.importorskip("distributed", reason="installed by scripts/bootstrap.py")

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "reproduce_paper.py"


def reproduce(*arguments) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--only", "open_room", *map(str, arguments)],
        capture_output=True,
        text=True,
        timeout=1200,
    )


def without_timing(report: Path) -> str:
    """The report up to its timing section, without the milliseconds-per-step column."""
    lines = report.read_text().split("## Where the time goes")[0].splitlines()
    timed = [i for i, line in enumerate(lines) if line.endswith("| ms_per_step |")]
    for header in timed:
        row = header
        while row < len(lines) and lines[row].startswith("|"):
            lines[row] = lines[row].rsplit("|", 2)[0]
            row += 1
    assert timed, "the tables of every experiment are in the report"
    return "\n".join(lines)


def test_a_dask_cluster_runs_the_same_jobs_and_the_report_equals_the_process_pools(tmp_path):
    pool = reproduce("--workers", "2", "--out", tmp_path / "pool", "--cache", tmp_path / "a")
    assert pool.returncode == 0, pool.stderr[-3000:]
    # Loopback only, two single-threaded worker processes, no dashboard.
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        dask = reproduce(
            "--dask",
            cluster.scheduler_address,
            "--out",
            tmp_path / "dask",
            "--cache",
            tmp_path / "b",
        )
        assert dask.returncode == 0, dask.stderr[-3000:]
        # The cluster's results were kept by content: a second pass computes nothing.
        again = reproduce(
            "--dask",
            cluster.scheduler_address,
            "--out",
            tmp_path / "again",
            "--cache",
            tmp_path / "b",
        )
    assert again.returncode == 0, again.stderr[-3000:]
    progress = [line for line in again.stdout.splitlines() if line.startswith("[")]
    assert progress and all(": cached (" in line for line in progress)
    assert without_timing(tmp_path / "dask" / "REPORT.md") == without_timing(
        tmp_path / "pool" / "REPORT.md"
    )
    claims = [
        json.loads((tmp_path / run / "measures.json").read_text())["claims"]
        for run in ("pool", "dask")
    ]
    assert claims[0] == claims[1]
    assert sorted(p.name for p in (tmp_path / "a").glob("*.npz")) == sorted(
        p.name for p in (tmp_path / "b").glob("*.npz")
    )


def test_an_unreachable_scheduler_is_named(tmp_path):
    finished = reproduce(
        "--dask", "tcp://127.0.0.1:9", "--cache", tmp_path / "c", "--out", tmp_path
    )
    assert finished.returncode != 0
    assert "--dask tcp://127.0.0.1:9: no Dask scheduler answers there" in finished.stderr
