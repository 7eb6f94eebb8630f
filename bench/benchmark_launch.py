#!/usr/bin/env python3
"""Benchmark: the launch file's start, end and Ctrl-C, through launch.LaunchService.

Runs launch/eg_ros.launch.py (installed) three times in a session of its own: a short run to its
end (seconds from start to return, and whether any process was left), then a long one stopped by
SIGINT once the explorer explores (seconds from the signal until no node is left, and until no
process of the session, the launch included, is left). Needs launch_ros: ROS 2's, or the
packages scripts/launch_packages.py builds into build/launch (built here if needed)."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

RUN_LAUNCH = (
    "import sys\n"
    "from ament_index_python.packages import get_package_share_directory\n"
    "from launch import LaunchService\n"
    "from launch.actions import IncludeLaunchDescription\n"
    "from launch.launch_description_sources import PythonLaunchDescriptionSource\n"
    "path = get_package_share_directory('eg_ros') + '/launch/eg_ros.launch.py'\n"
    "service = LaunchService(argv=sys.argv[1:])\n"
    "service.include_launch_description(IncludeLaunchDescription(\n"
    "    PythonLaunchDescriptionSource(path),\n"
    "    launch_arguments=[tuple(a.split(':=', 1)) for a in sys.argv[1:]]))\n"
    "sys.exit(service.run())\n"
)


def environment(domain: int, launch: dict) -> dict:
    """A launch's environment on ``domain``: the nodes', with ``launch``'s paths to the launch
    packages."""
    env = node_environment(domain)
    env.update({name: launch[name] for name in LAUNCH_PATHS if name in launch})
    return env


def alive(process: subprocess.Popen, nodes_only: bool = False) -> bool:
    """Whether a process of the launch's session is left: any, or any but the launch itself."""
    process.poll()
    found = subprocess.run(["pgrep", "-s", str(process.pid)], capture_output=True, text=True)
    pids = {int(pid) for pid in found.stdout.split()}
    return bool(pids - {process.pid}) if nodes_only else bool(pids)


def launch(params: Path, log: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", RUN_LAUNCH, f"params_file:={params}"],
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        cwd="/",
    )


def params_file(folder: Path, steps: int) -> Path:
    path = folder / f"steps_{steps}.yaml"
    path.write_text(f"explorer:\n  ros__parameters:\n    steps: {steps}\n")
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=300, help="steps of the short run")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind")
    arguments = parser.parse_args()
    launch_env = launch_environment(dict(os.environ))
    if launch_env is None:
        raise SystemExit("launch_ros does not import here and ../shared/ros-launch is not there")
    # A domain no other eg_ros run of this machine holds (tests and runs take the same locks).
    domain, lock = claim_domain_id(None)
    env = environment(domain, launch_env)
    with lock, tempfile.TemporaryDirectory(prefix="eg_ros_launch_bench_") as scratch:
        folder = Path(scratch)
        for repeat in range(arguments.repeats):
            started = time.monotonic()
            process = launch(params_file(folder, arguments.steps), folder / "short.log", env)
            code = process.wait(timeout=600)
            print(
                f"run {repeat}: {arguments.steps} steps, launch returned {code} after "
                f"{time.monotonic() - started:.1f} s; processes left: {alive(process)}"
            )
            log = folder / "long.log"
            process = launch(params_file(folder, 50_000), log, env)
            while "exploring from state" not in log.read_text():
                time.sleep(0.05)
            os.killpg(process.pid, signal.SIGINT)
            signalled = time.monotonic()
            while alive(process, nodes_only=True):
                time.sleep(0.01)
            nodes_gone = time.monotonic() - signalled
            while alive(process):
                time.sleep(0.01)
            print(
                f"run {repeat}: Ctrl-C to no node left {nodes_gone:.2f} s, to no process left "
                f"{time.monotonic() - signalled:.2f} s; launch returned {process.returncode}"
            )
    return 0


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
sys.path.insert(0, str(ROOT))

from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402
from launch_packages import LAUNCH_PATHS, launch_environment  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main())
