"""The allocator tuning the explorer and the nodes apply (eg_ros.core.allocator): in force on
glibc, opt-out."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
PROBE = "from eg_ros.core.allocator import reuse_freed_memory as r; print(r(), r())"


def run_probe(**extra_env: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("EG_ROS_DEFAULT_MALLOC", None)
    env.update(extra_env)
    return subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True
    ).stdout.split()


def test_thresholds_are_raised_once_on_glibc():
    # This machine runs glibc: mallopt must accept both thresholds, and a second call changes
    # nothing.
    assert run_probe() == ["True", "True"]


def test_opt_out_leaves_the_allocator_alone():
    assert run_probe(EG_ROS_DEFAULT_MALLOC="1") == ["False", "False"]
