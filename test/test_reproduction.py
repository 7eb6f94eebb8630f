"""The one-command reproduction (--quick): report, figures, a table computed from the runs,
resuming."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eg_ros.core.world import GridWorld
from eg_ros.reproduction import metrics

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "reproduce_paper.py"


def reproduce(*arguments):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, arguments)],
        capture_output=True,
        text=True,
        timeout=1200,
    )


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reproduction")
    finished = reproduce("--quick", "--out", folder / "report", "--cache", folder / "cache")
    assert finished.returncode == 0, finished.stderr[-3000:]
    return folder, finished.stdout


def cached_runs(cache: Path, experiment: str, label: str) -> list[dict]:
    runs = []
    for path in cache.glob("*.npz"):
        with np.load(path) as data:
            spec = json.loads(str(data["spec"]))
            if spec["experiment"] == experiment and spec["label"] == label:
                runs.append(
                    {"visits": data["visits"], "action_counts": data["action_counts"], **spec}
                )
    return runs


def test_quick_reproduction_writes_the_report_and_every_figure(quick):
    folder, stdout = quick
    report = (folder / "report" / "REPORT.md").read_text()
    for figure in (
        "fig1_visitation",
        "fig2_visitation",
        "fig2d_lava_ratio",
        "fig3_visitation",
        "fig3_actions",
        "fig4_visitation",
        "fig4_halves",
    ):
        png = folder / "report" / f"{figure}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", figure
        assert f"![{figure}.png]({figure}.png)" in report
    assert "| Fig. | claim | measured quantity | value | verdict |" in report
    # Every experiment family and every explorer of the paper plus the extras ran with 2 seeds.
    for name in (
        "open_room",
        "two_rooms",
        "four_rooms",
        "lava_room",
        "action_noise_small",
        "action_noise_medium",
        "action_noise_large",
        "state_noise_room",
    ):
        assert f"### {name} " in report
    assert "| EG T=4 | 2 |" in report and "| novelty *extra* | 2 |" in report
    assert "EG T=1 predictive *extra*" in report
    assert "Quick mode" in report


def test_report_values_are_computed_from_the_recorded_runs(quick):
    folder, _ = quick
    report = (folder / "report" / "REPORT.md").read_text()
    world = GridWorld.from_preset("open_room")
    ig = cached_runs(folder / "cache", "open_room", "IG")
    assert sorted(run["seed"] for run in ig) == [201, 202] and all(
        run["visits"].sum() == 100 for run in ig
    )

    def variation(runs):
        return metrics.Summary(np.array([np.std(r["visits"]) / r["visits"].mean() for r in runs]))

    def ratio(runs):
        return metrics.Summary(
            np.array([metrics.inner_to_wall_ratio(world, r["visits"]) for r in runs])
        )

    walk = cached_runs(folder / "cache", "open_room", "random")
    assert "| IG visits states about uniformly in a deterministic world | " in report
    assert f"| {ratio(ig)} vs {ratio(walk)} (p = " in report
    assert f"; CV {variation(ig)} vs {variation(walk)} |" in report
    lava_world = GridWorld.from_preset("lava_room")
    lava = lava_world.grid.lava

    def lava_ratio(run):
        return run["visits"][lava].mean() / run["visits"][~lava].mean()

    ig_mean = np.nanmean([lava_ratio(r) for r in cached_runs(folder / "cache", "lava_room", "IG")])
    eg3 = metrics.Summary(
        np.array(
            [lava_ratio(r) / ig_mean for r in cached_runs(folder / "cache", "lava_room", "EG T=3")]
        )
    )
    assert f"| {eg3} vs " in report
    measures = json.loads((folder / "report" / "measures.json").read_text())
    for claim in measures["claims"]:
        assert (
            f"| {claim['figure']} | {claim['claim']} | {claim['quantity']} | {claim['value']} |"
            in report
        )


def test_a_second_run_resumes_from_the_cache(quick):
    folder, _ = quick
    again = reproduce("--quick", "--out", folder / "report_again", "--cache", folder / "cache")
    assert again.returncode == 0, again.stderr[-3000:]
    progress = [line for line in again.stdout.splitlines() if line.startswith("[")]
    assert len(progress) == 98 and all(
        line.endswith(")") and ": cached (" in line for line in progress
    )
    first = (folder / "report" / "REPORT.md").read_text().split("## Where the time goes")[0]
    second = (folder / "report_again" / "REPORT.md").read_text().split("## Where the time goes")[0]
    assert first == second


def test_paper_only_runs_the_papers_explorers_alone(quick, tmp_path):
    # On a copy of the quick reproduction's cache: every run it needs is there, extras too.
    shutil.copytree(quick[0] / "cache", tmp_path / "cache")
    finished = reproduce(
        "--quick",
        "--paper-only",
        "--only",
        "lava_room",
        "--out",
        tmp_path / "report",
        "--cache",
        tmp_path / "cache",
    )
    assert finished.returncode == 0, finished.stderr[-3000:]
    runs = [line.split(" / ") for line in finished.stdout.splitlines() if line.startswith("[")]
    assert {label for _, label, _ in runs} == {"IG", "EG T=1", "EG T=2", "EG T=3", "EG T=4"}
    assert len(runs) == 10 and all(": cached (" in seed for _, _, seed in runs)
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert "**Paper only**" in report and "*extra* |" not in report  # no row of an extra explorer
    assert "| EG T=4 | 2 |" in report


def test_the_ros_path_reproduces_the_core_runs_exactly(tmp_path):
    pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")
    # The paper's explorers alone: the extras' criteria and gain modes through the graph are
    # test_graph's.
    common = ["--only", "two_rooms", "--paper-only", "--runs", "1", "--steps", "60"]
    common += ["--cache", tmp_path / "cache"]
    core = reproduce(*common, "--out", tmp_path / "core")
    graph = reproduce(*common, "--ros", "--out", tmp_path / "ros")
    assert core.returncode == 0, core.stderr[-3000:]
    assert graph.returncode == 0, graph.stderr[-3000:]
    assert "engine `ros`" in (tmp_path / "ros" / "REPORT.md").read_text()
    runs: dict[tuple[str, str], dict] = {}
    for path in (tmp_path / "cache").glob("*.npz"):
        with np.load(path) as data:
            spec = json.loads(str(data["spec"]))
            runs[spec["label"], spec["engine"]] = {
                "visits": data["visits"],
                "actions": data["action_counts"],
            }
    labels = {label for label, _ in runs}
    assert labels == {"IG", "EG T=1"}
    for label in labels:
        assert np.array_equal(runs[label, "ros"]["visits"], runs[label, "core"]["visits"]), label
        assert np.array_equal(runs[label, "ros"]["actions"], runs[label, "core"]["actions"]), label


def test_the_open_rooms_explorers_explore_a_map_file_keyed_by_its_content(tmp_path):
    from eg_ros.reproduction.runner import RunSpec

    image = np.full((20, 30), 254, dtype=np.uint8)
    image[:, 14:16] = 0  # a wall with a door
    image[8:12, 14:16] = 254
    (tmp_path / "map.pgm").write_bytes(b"P5\n# a comment\n30 20\n255\n" + image.tobytes())
    (tmp_path / "map.yaml").write_text("image: map.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    world = str(tmp_path / "map.yaml")
    finished = reproduce(
        "--world", world, "--runs", 1, "--steps", 40, "--paper-only",
        "--out", tmp_path / "report", "--cache", tmp_path / "cache",
    )  # fmt: skip
    assert finished.returncode == 0, finished.stderr[-3000:]
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert f"world `{world}`" in report and "| EG T=3 | 1 |" in report
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 4  # IG and EG at T = 1, 2, 3
    spec = RunSpec("open_room", world, "IG", {"criterion": "ig"}, 0, 40)
    before = spec.key("v")
    image[8:12, 14:16] = 0  # the door closed: the same path, another world
    (tmp_path / "map.pgm").write_bytes(b"P5\n30 20\n255\n" + image.tobytes())
    assert spec.key("v") != before
    bad = reproduce("--world", tmp_path / "absent.yaml", "--out", tmp_path / "x")
    assert bad.returncode == 2 and "--world: no map file" in bad.stderr
