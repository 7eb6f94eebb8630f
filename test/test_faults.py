"""Crashes in the middle of a run: any SIGKILLed node is respawned, and the run still equals an
uninterrupted core run, with every step recorded exactly once. Real processes, own domain each."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")

from eg_ros.run.bag import read_bag_transitions  # noqa: E402
from eg_ros.run.shm_ports import own_ports  # noqa: E402
from eg_ros.stacks import STACKS_SIGNAL, ask_for_stacks  # noqa: E402
from eg_ros.transition_record import (  # noqa: E402
    RecordError,
    Step,
    TransitionRecord,
    read_transitions,
    read_try_outs,
)  # noqa: E402
from eg_ros.core.world import Transition  # noqa: E402

STEPS = 400


def start_run(tmp_path: Path, *arguments: str) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_experiment.py"),
            "--world",
            "lava_room",
            "--steps",
            str(STEPS),
            "--seed",
            "2",
            "--out",
            str(out),
            "--compare-core",
            "--quiet",
            # Under the test's own timeout: a run stuck after a respawn ends naming where each
            # node waits.
            "--stall-timeout",
            "90",
            *arguments,
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return process, out


def wait_for_recorded(
    process: subprocess.Popen, out: Path, count: int, timeout: float = 120.0
) -> None:
    """Return once the model's record holds ``count`` transitions; AssertionError with the run's
    own error once it ended, or with where every process waits after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if len(read_transitions(out / "model_record.sqlite")) >= count:
                return
        except Exception:  # noqa: BLE001 - the record may not exist yet
            pass
        if process.poll() is not None:
            _, stderr = process.communicate()
            raise AssertionError(
                f"the run ended (exit {process.returncode}) before its record held {count}"
                f" transitions:\n{stderr[-8000:]}"
            )
        time.sleep(0.1)
    where = stacks(process, out)
    raise AssertionError(f"the record did not reach {count} transitions in {timeout} s:\n{where}")


def stacks(process: subprocess.Popen, out: Path) -> str:
    """Their logs' last lines, then where the run script and each of its nodes wait; the run
    script killed."""
    # The tails first: the answers go to the same logs, and are printed below from the question.
    logs = {log.stem: log.read_text()[-2000:] for log in (out / "logs").glob("*.log")}
    started = out / "nodes.json"
    nodes = json.loads(started.read_text()) if started.exists() else {}
    where = ask_for_stacks(
        {name: node["pid"] for name, node in nodes.items()},
        {name: out / "logs" / f"{name}.log" for name in nodes},
    )
    os.kill(process.pid, STACKS_SIGNAL)
    time.sleep(1.0)
    process.kill()
    _, stderr = process.communicate()
    return f"logs: {logs}\n{where}\n[run script] {stderr[-4000:]}"


def ended_well(process: subprocess.Popen, out: Path) -> str:
    """The run's stderr, once it ended with exit 0; AssertionError with its error, or with where
    every process waits if it did not end within 300 s of the fault."""
    try:
        _, stderr = process.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        where = stacks(process, out)
        raise AssertionError(f"the run did not end in 300 s after the fault:\n{where}") from None
    assert process.returncode == 0, stderr[-8000:]
    return stderr


@pytest.mark.parametrize(
    "victim, criterion",
    [("model", "ig"), ("empowerment", "eg"), ("gridworld", "eg"), ("explorer", "pe")],
)
def test_a_killed_node_is_respawned_and_the_run_equals_the_core(tmp_path, victim, criterion):
    process, out = start_run(tmp_path, "--criterion", criterion, "--horizon", "1")
    wait_for_recorded(process, out, STEPS // 3)
    pid = json.loads((out / "nodes.json").read_text())[victim]["pid"]
    os.kill(pid, signal.SIGKILL)
    stderr = ended_well(process, out)
    assert f"node '{victim}' died with exit code -9; respawning it (1 of at most 3)" in stderr
    summary = json.loads((out / "summary.json").read_text())
    # Visits and actions equal an uninterrupted in-process run with the same seed.
    assert summary["graph_equals_core"] is True
    assert summary["respawns"] == {victim: 1}
    assert summary["restarts"] == {}
    # The posterior holds exactly one count per executed step; the record holds every step exactly
    # once.
    assert summary["model_transitions"] == summary["recorded_transitions"] == STEPS
    record = read_transitions(out / "model_record.sqlite")
    assert [row[0] for row in record] == list(range(STEPS))
    # The run can be recomputed from the record alone, and from the bag alone.
    visits = np.bincount([row[1] for row in record], minlength=len(np.load(out / "visits.npy")))
    assert np.array_equal(visits, np.load(out / "visits.npy"))
    bag = read_bag_transitions(out / "bag")
    assert bag.tolist() == [list(row[1:]) for row in record]
    assert np.array_equal(np.bincount(bag[:, 0], minlength=len(visits)), visits)
    assert json.loads((out / "nodes.json").read_text())[victim]["respawns"] == 1
    log = (out / "logs" / f"{victim}.log").read_text()
    assert {
        "model": "rebuilt from the record",
        "empowerment": "resynchronising from the model's snapshot (start)",
        "gridworld": "resumed from the record",
        "explorer": "resumed a run at step",
    }[victim] in log
    assert (
        [row[1:] for row in read_transitions(out / "world_record.sqlite")]
        == [row[1:] for row in record]
    )


def test_without_respawn_a_dead_node_ends_the_run_naming_it(tmp_path):
    process, out = start_run(tmp_path, "--criterion", "ig", "--no-respawn")
    wait_for_recorded(process, out, 50)
    os.kill(json.loads((out / "nodes.json").read_text())["model"]["pid"], signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 2, stderr[-8000:]
    assert "node 'model' died with exit code -9; its last log lines:" in stderr


def test_a_node_alive_but_stuck_ends_the_run_naming_the_stall(tmp_path):
    # SIGSTOP: the explorer stays alive and does nothing, so no respawn can help. Not a server: the
    # run script may still be waiting for a server's discovery when the explorer, started beside
    # them, has taken its first steps.
    process, out = start_run(
        tmp_path, "--criterion", "eg", "--stall-timeout", "6", "--progress-every", "10"
    )
    wait_for_recorded(process, out, 50)
    pid = json.loads((out / "nodes.json").read_text())["explorer"]["pid"]
    os.kill(pid, signal.SIGSTOP)
    try:
        _, stderr = process.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):  # gone once the graph was stopped
            os.kill(pid, signal.SIGCONT)
    assert process.returncode == 1, stderr[-3000:]
    assert re.search(r"no progress for 6 s at step \d+ of 400, though every node is alive", stderr)
    for node in ("gridworld", "model", "empowerment", "explorer"):
        assert f"[{node}]" in stderr
    # Where each node waits: the frozen one is named; the others, alive, serve in spin().
    where = stderr.split("where each node waits:\n")[1]
    assert "[explorer] stopped (state T): a stopped process cannot answer" in where
    for node in ("gridworld", "model", "empowerment"):
        answer = where.split(f"[{node}] ")[1].split("\n[")[0]
        assert "(most recent call first)" in answer
        assert re.search(r"executor\.py.* in spin", answer)
    assert not (out / "summary.json").exists()
    nodes = json.loads((out / "nodes.json").read_text())
    for node in nodes.values():  # the graph was stopped, the frozen node too
        assert not Path(f"/proc/{node['pid']}").exists()


def test_a_node_new_processes_cannot_reach_is_restarted_and_the_run_equals_the_core(tmp_path):
    # The respawn storm's hang: a gridworld up, that older processes reach and newcomers do not.
    # Unlinking its shared-memory ports makes one: a newcomer opening a port by name creates a
    # new one that nobody listens on, while older processes keep the old one mapped. The model's
    # respawn then waits for the gridworld's world, and no process dies for a respawn to follow.
    process, out = start_run(
        tmp_path, "--criterion", "eg", "--recover-after", "3", "--progress-every", "10"
    )
    wait_for_recorded(process, out, 50)
    nodes = json.loads((out / "nodes.json").read_text())
    ports = own_ports(nodes["gridworld"]["pid"])
    assert ports, "the gridworld holds no shared-memory port"
    for port in ports:
        port.unlink()
    os.kill(nodes["model"]["pid"], signal.SIGKILL)
    stderr = ended_well(process, out)
    assert (
        "node 'gridworld' did not answer a newly joining process within 10 s, the run making no"
        " progress for 3 s or more (its shared-memory port(s) "
    ) in stderr
    assert "replaced in /dev/shm); restarting it (1 of at most 3)" in stderr
    for port in ports:
        assert port.name in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["graph_equals_core"] is True
    assert summary["respawns"] == {"model": 1}
    assert summary["restarts"]["gridworld"] == 1
    assert summary["model_transitions"] == summary["recorded_transitions"] == STEPS
    assert "resumed from the record" in (out / "logs" / "gridworld.log").read_text()


def test_record_refuses_another_run_a_repeated_step_and_a_hole(tmp_path):
    path = tmp_path / "model_record.sqlite"
    record = TransitionRecord(path, {"world": "open_room", "alpha": 0.01})
    record.append(Transition(0, 3, 1, 4))
    record.append(Transition(1, 4, 4, 4))
    with pytest.raises(RecordError, match="holds steps 0..1; cannot append step 1"):
        record.append(Transition(1, 4, 4, 4))
    assert (
        len(record) == 2 and record[1] == Step(1, 4, 4, 4) and record[0:5] == record.transitions()
    )
    record.append(Step(2, 4, 2, 4, -1, (4, 5, 4)))  # a step whose model learnt its try-outs
    assert (
        record[2].try_outs == (4, 5, 4)
        and record[2].learnt == (4, 5, 4)
        and record[1].learnt is None
    )
    assert read_try_outs(path) == [(), (), (4, 5, 4)]
    with pytest.raises(IndexError, match="step 3 not executed"):
        record[3]
    record.close()
    assert TransitionRecord(path, {"world": "open_room", "alpha": 0.01}).count == 3
    with pytest.raises(RecordError, match="belongs to another run"):
        TransitionRecord(path, {"world": "lava_room", "alpha": 0.01})
    import sqlite3

    with sqlite3.connect(path) as db:
        db.execute("INSERT INTO transitions VALUES (5, 1, 1, 1, -1, '')")
    with pytest.raises(RecordError, match="steps are missing"):
        TransitionRecord(path, {"world": "open_room", "alpha": 0.01})


def test_a_run_reads_its_steps_from_the_gridworld_record_and_refuses_one_short(tmp_path):
    from eg_ros.run.errors import ExperimentError
    from eg_ros.run.results import recorded_steps

    path = tmp_path / "world_record.sqlite"
    record = TransitionRecord(path, {"world": "open_room"})
    for step in (Transition(0, 3, 1, 4), Step(1, 4, 4, 4, -1, (4, 4)), Transition(2, 4, 2, 5, 40)):
        record.append(step)
    record.close()
    assert recorded_steps(path, 3).tolist() == [[3, 1, 4, -1], [4, 4, 4, -1], [4, 2, 5, 40]]
    assert recorded_steps(path, 2).tolist() == [[3, 1, 4, -1], [4, 4, 4, -1]]
    with pytest.raises(ExperimentError, match="holds 3 of the 5 steps of the run"):
        recorded_steps(path, 5)


def test_a_record_written_before_try_outs_opens_and_grows(tmp_path):
    import sqlite3

    path = tmp_path / "old.sqlite"
    with sqlite3.connect(path) as db:
        db.executescript(
            "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);CREATE TABLE"
            " transitions (step INTEGER PRIMARY KEY, state INTEGER NOT NULL, action INTEGER NOT"
            " NULL, next_state INTEGER NOT NULL, reset_to INTEGER NOT NULL);INSERT INTO meta"
            " VALUES ('identity', '{\"world\": \"open_room\"}');INSERT INTO transitions VALUES (0,"
            " 3, 1, 4, -1);"
        )
    record = TransitionRecord(path, {"world": "open_room"})
    record.append(Step(1, 4, 4, 4, -1, (4, 4)))
    assert record.transitions() == [Step(0, 3, 1, 4), Step(1, 4, 4, 4, -1, (4, 4))]
    record.close()


def test_the_in_memory_log_of_steps_returns_what_was_appended():
    from eg_ros.core.world import GridWorld
    from eg_ros.transition_record import TransitionLog

    world = GridWorld.from_preset("lava_room", seed=2)
    steps = [
        Step.of(world.step(k % 5), (k % 3,) * (k % 2)) for k in range(3000)
    ]  # grows past its first
    log = TransitionLog(steps[:10])  # allocation twice
    for transition in steps[10:]:
        log.append(transition)
    assert (
        len(log) == 3000
        and log[:] == steps
        and log[2999] == steps[2999]
        and log[100:105] == steps[100:105]
    )
    with pytest.raises(RecordError, match="step 7 appended after 3000 steps"):
        log.append(steps[7])
    with pytest.raises(IndexError, match="step 3000 not executed"):
        log[3000]
