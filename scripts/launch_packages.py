"""The ROS 2 launch packages for the launch tests and benchmark: ROS 2's own where they import,
otherwise built once per source archive from ../shared/ros-launch into build/launch.

A set-up step of the test tooling, like the workspace build: scripts/run_tests.py builds them
before pytest starts, so that no test spends its time on a build."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
BUILD_SCRIPT = ROOT.parent / "shared" / "ros-launch" / "build.sh"
PREFIX = ROOT / "build" / "launch"
#: The variables that find the launch packages.
LAUNCH_PATHS = ("PYTHONPATH", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH")


class LaunchBuildError(RuntimeError):
    """The launch packages' build failed; the message holds its output."""


def has_launch_ros(env: dict[str, str]) -> bool:
    """Whether launch and launch_ros import under ``env``."""
    probe = [sys.executable, "-c", "from launch import LaunchService; import launch_ros"]
    # Not from the checkout, whose launch/ folder would pass for the launch package.
    return subprocess.run(probe, env=env, capture_output=True, cwd="/").returncode == 0


def is_built() -> bool:
    """Whether build/launch holds a build of today's source archive."""
    stamp = PREFIX / ".source-digest"
    archive = BUILD_SCRIPT.parent / "src.tgz"
    return stamp.exists() and archive.exists() and stamp.read_text() == _source_digest()


def launch_environment(
    env: dict[str, str], log: Callable[[str], None] = print
) -> dict[str, str] | None:
    """``env`` if ROS 2's launch packages import under it, else ``env`` plus the paths of those in
    build/launch, built first (saying so with ``log``) unless today's build is there; None if
    neither is possible (no build script beside the checkout)."""
    if has_launch_ros(env):
        return dict(env)
    if not is_built():
        if not BUILD_SCRIPT.exists():
            return None
        log(f"build the launch packages (for the launch tests) into {PREFIX}: {BUILD_SCRIPT}")
        built = subprocess.run(
            ["bash", str(BUILD_SCRIPT), str(PREFIX), sys.prefix], capture_output=True, text=True
        )
        if built.returncode != 0:
            raise LaunchBuildError(
                f"{BUILD_SCRIPT} failed (exit {built.returncode}):\n{built.stdout}{built.stderr}"
            )
        (PREFIX / ".source-digest").write_text(_source_digest())
    env = dict(env)
    site = sorted(PREFIX.glob("lib/python3*/site-packages"))[-1]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), env.get("PYTHONPATH")]))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        filter(None, [env.get("AMENT_PREFIX_PATH"), str(PREFIX)])
    )
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        filter(None, [str(PREFIX / "lib"), env.get("LD_LIBRARY_PATH")])
    )
    return env


def _source_digest() -> str:
    return hashlib.sha256((BUILD_SCRIPT.parent / "src.tgz").read_bytes()).hexdigest()
