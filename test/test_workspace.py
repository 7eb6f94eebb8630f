"""A ROS user's workspace build: the repository in ``<ws>/src/eg_ros``, built from ``<ws>`` with
the README's command, which names the interface package (colcon stops at the repository's own
package.xml and never finds ``msg_defs/`` below it).

The set-up (scripts/bootstrap.py) builds with that command, in a workspace whose ``src/eg_ros`` is
this checkout, so every fresh machine and every clean clone runs it; these tests check that it did,
that both packages are found through the ament index, and that a workspace of the tracked files
alone finds exactly the two packages."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402


def test_the_readme_gives_the_workspace_build_the_set_up_runs():
    readme = (ROOT / "README.md").read_text()
    assert f"cd ~/ws && {' '.join(bootstrap.WORKSPACE_BUILD)}" in readme
    assert (bootstrap.WORKSPACE / "src" / "eg_ros").resolve() == ROOT


def test_the_set_up_built_both_packages_from_the_workspace():
    cache = (ROOT / "build" / "eg_ros_interfaces" / "CMakeCache.txt").read_text()
    source = re.search(r"^CMAKE_HOME_DIRECTORY:INTERNAL=(.*)$", cache, re.M).group(1)
    assert Path(source) == bootstrap.WORKSPACE / "src" / "eg_ros" / "msg_defs"
    # colcon's own record of the last build in the workspace: the README's arguments.
    logged = (bootstrap.WORKSPACE / "log" / "latest_build" / "logger_all.log").read_text()
    assert repr(bootstrap.WORKSPACE_BUILD[1:])[1:-1] in logged
    lookup = (
        "from ament_index_python.packages import get_package_share_directory as share;"
        "from ament_index_python.resources import get_resource;"
        "print(share('eg_ros'));print(share('eg_ros_interfaces'));"
        "print(get_resource('rosidl_interfaces', 'eg_ros_interfaces')[0])"
    )
    env = bootstrap.base_environment(bootstrap.system_ros_setup())
    found = subprocess.run(
        ["bash", "-c", f"source install/setup.bash && python -c \"{lookup}\""],
        cwd=ROOT,
        env={**env, "AMENT_PREFIX_PATH": ""},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert found.returncode == 0, found.stderr[-2000:]
    eg_ros, interfaces, interface_list = found.stdout.split("\n", 2)
    assert eg_ros.startswith(str(bootstrap.INSTALL))
    assert interfaces.startswith(str(bootstrap.INSTALL))
    assert "action/Explore.action" in interface_list and "msg/WorldInfo.msg" in interface_list
    assert os.path.isfile(Path(interfaces) / "action" / "Explore.action")


def test_a_workspace_of_the_tracked_files_finds_exactly_both_packages(tmp_path):
    source = tmp_path / "ws" / "src" / "eg_ros"
    source.mkdir(parents=True)
    tracked = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.split()
    archive = tmp_path / "checkout.tar"
    with tarfile.open(archive, "w") as tar:
        for name in tracked:
            if not name.startswith("reports/") and (ROOT / name).is_file():
                tar.add(ROOT / name, arcname=name)
    with tarfile.open(archive) as tar:
        tar.extractall(source, filter="data")
    listed = subprocess.run(
        ["colcon", "list", *bootstrap.WORKSPACE_BUILD[2:]],
        cwd=tmp_path / "ws",
        env=bootstrap.base_environment(bootstrap.system_ros_setup()),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert listed.returncode == 0, listed.stderr[-2000:]
    packages = sorted(tuple(line.split("\t")) for line in listed.stdout.splitlines())
    assert packages == [
        ("eg_ros", "src/eg_ros", "(ros.ament_python)"),
        ("eg_ros_interfaces", "src/eg_ros/msg_defs", "(ros.ament_cmake)"),
    ]
