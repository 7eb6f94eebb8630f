"""The launch file through launch.LaunchService, what `ros2 launch eg_ros eg_ros.launch.py` runs.

The launch packages come from ROS 2 where it is installed; otherwise from build/launch, which
scripts/launch_packages.py builds from ../shared/ros-launch (scripts/run_tests.py, before the
tests start). Without either the tests are skipped, saying why. Each launch runs in a process of
its own (LaunchService must own its main thread and the nodes' signals), in its own session, so
that "nothing left running" can be checked."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from eg_ros.core.explorer import ExplorerConfig, explore
from eg_ros.core.world import GridWorld
from eg_ros.run.domains import claim_domain_id, node_environment
from eg_ros.transition_record import read_transitions
from launch_packages import BUILD_SCRIPT, LAUNCH_PATHS, has_launch_ros, launch_environment

pytestmark = pytest.mark.process

RUN_LAUNCH = """
import sys
from ament_index_python.packages import get_package_share_directory
from launch import LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource

path = get_package_share_directory("eg_ros") + "/launch/eg_ros.launch.py"
service = LaunchService(argv=sys.argv[1:])
service.include_launch_description(
    IncludeLaunchDescription(
        PythonLaunchDescriptionSource(path),
        launch_arguments=[tuple(a.split(":=", 1)) for a in sys.argv[1:]],
    )
)
sys.exit(service.run())
"""


@pytest.fixture(scope="module")
def launch_env() -> dict:
    """The environment in which launch_ros imports: this one, or this one plus the packages
    built from ../shared/ros-launch (scripts/run_tests.py builds them before the tests)."""
    env = launch_environment(dict(os.environ))
    if env is None:
        pytest.skip(f"launch_ros does not import and {BUILD_SCRIPT} is not there to build it")
    assert has_launch_ros(env), "the launch packages were built but do not import"
    return env


def start_launch(env: dict, log: Path, *arguments: str) -> tuple[subprocess.Popen, object]:
    """A launch of eg_ros.launch.py with ``arguments`` (name:=value) on a free domain, in a new
    session, its output into the file ``log`` (a pipe nobody reads would stall it), its temporary
    files into launch_tmp beside ``log``; returns the process and the domain's lock."""
    domain, lock = claim_domain_id(None)
    run_env = node_environment(domain)
    run_env.update({name: env[name] for name in LAUNCH_PATHS if name in env})
    run_env["TMPDIR"] = str(launch_tmp(log))
    launch_tmp(log).mkdir(exist_ok=True)
    process = subprocess.Popen(
        [sys.executable, "-c", RUN_LAUNCH, *arguments],
        env=run_env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        cwd="/",
    )
    return process, lock


def launch_tmp(log: Path) -> Path:
    """The temporary folder of the launch whose output is ``log``."""
    return log.parent / "launch_tmp"


def session_alive(process: subprocess.Popen) -> bool:
    """Whether any process of the launch's session (the launch and its nodes) is still running."""
    process.poll()  # reap the launch itself, which would otherwise linger as a zombie
    found = subprocess.run(["pgrep", "-s", str(process.pid)], capture_output=True)
    return found.returncode == 0


def finish(process: subprocess.Popen, lock, log: Path, timeout: float = 240) -> str:
    """Wait for the launch to end by itself; its output. Kills the session if it does not."""
    try:
        process.wait(timeout=timeout)
    finally:
        if process.poll() is None or session_alive(process):
            os.killpg(process.pid, signal.SIGKILL)
        lock.close()
    return log.read_text()


def write_params(path: Path, world_record: Path, steps: int) -> Path:
    path.write_text(
        "gridworld:\n"
        "  ros__parameters:\n"
        "    world: action_noise_small\n"
        "    seed: 4\n"
        f"    world_record: {world_record}\n"
        "explorer:\n"
        "  ros__parameters:\n"
        f"    steps: {steps}\n"
        "    seed: 4\n"
        "    horizon: 1\n"
    )
    return path


def test_a_short_run_ends_by_itself_with_the_cores_transitions(launch_env, tmp_path):
    record = tmp_path / "world.sqlite"
    params = write_params(tmp_path / "short.yaml", record, 300)
    log = tmp_path / "launch.log"
    process, lock = start_launch(launch_env, log, f"params_file:={params}")
    output = finish(process, lock, log)
    assert process.returncode == 0, output[-3000:]
    assert not session_alive(process), "a node outlived the launch"
    assert not list(launch_tmp(log).iterdir()), "the launch left temporary files"
    executed = np.array(read_transitions(record))
    core = explore(
        GridWorld.from_preset("action_noise_small", seed=4),
        ExplorerConfig(horizon=1, seed=4),
        300,
    )
    assert len(executed) == 300
    assert executed[:, 2].tolist() == core.actions
    assert executed[:, 1].tolist() == core.states


def test_a_run_under_a_namespace_reads_the_same_file(launch_env, tmp_path):
    params = write_params(tmp_path / "short.yaml", tmp_path / "world.sqlite", 60)
    log = tmp_path / "launch.log"
    process, lock = start_launch(
        launch_env, log, f"params_file:={params}", "namespace:=robot1"
    )
    output = finish(process, lock, log)
    assert process.returncode == 0, output[-3000:]
    # The file's sections reach the namespaced nodes: the world and the step count are its own.
    assert "[robot1.gridworld]: world 'action_noise_small'" in output
    assert "[robot1.explorer]: done: 60 steps" in output


def test_a_bad_parameter_file_is_refused_with_the_nodes_reason_and_nothing_left(
    launch_env, tmp_path
):
    params = tmp_path / "bad.yaml"
    params.write_text("explorer:\n  ros__parameters:\n    steps: 100\n    horizon: 99\n")
    log = tmp_path / "launch.log"
    process, lock = start_launch(launch_env, log, f"params_file:={params}")
    output = finish(process, lock, log)
    assert process.returncode == 1, output[-3000:]
    assert "[explorer] cannot start: horizon = 99 must be a whole number from 1 to 22" in output
    assert not session_alive(process), "a node outlived the refused launch"


def test_a_section_that_names_no_node_is_refused(launch_env, tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("explorr:\n  ros__parameters:\n    steps: 5\n")
    log = tmp_path / "launch.log"
    process, lock = start_launch(launch_env, log, f"params_file:={params}")
    output = finish(process, lock, log)
    assert process.returncode == 1
    assert "section 'explorr' is not a node of eg_ros" in output
    assert not session_alive(process)


def test_ctrl_c_stops_every_node(launch_env, tmp_path):
    params = write_params(tmp_path / "long.yaml", tmp_path / "world.sqlite", 50_000)
    log = tmp_path / "launch.log"
    process, lock = start_launch(launch_env, log, f"params_file:={params}")
    try:
        deadline = time.monotonic() + 120
        while "exploring from state" not in log.read_text():
            assert time.monotonic() < deadline and process.poll() is None, log.read_text()
            time.sleep(0.1)
        os.killpg(process.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
        deadline = time.monotonic() + 30
        while session_alive(process) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not session_alive(process), "nodes still running after Ctrl-C"
        assert process.wait(timeout=5) == 0
        assert not list(launch_tmp(log).iterdir()), "the launch left temporary files"
    finally:
        finish(process, lock, log, timeout=5)
