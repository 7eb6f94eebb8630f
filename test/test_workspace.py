"""A ROS user's workspace build: the repository cloned into ``<ws>/src/eg_ros`` and built from
``<ws>`` with the README's command, which names the interface package (colcon stops at the
repository's own package.xml and never finds ``msg_defs/`` below it). Both packages are then found
through the ament index, the action among the interfaces."""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

pytestmark = [pytest.mark.process, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

#: The README's workspace build, run in the workspace.
WORKSPACE_BUILD = ["colcon", "build", "--base-paths", "src", "src/eg_ros/msg_defs"]


def test_the_readme_builds_both_packages_in_a_workspace(tmp_path):
    readme = (ROOT / "README.md").read_text()
    assert " ".join(WORKSPACE_BUILD) in readme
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
    env = bootstrap.base_environment(bootstrap.system_ros_setup())
    built = subprocess.run(
        [
            *WORKSPACE_BUILD,
            "--cmake-args",
            f"-DPython3_EXECUTABLE={bootstrap.VENV_PYTHON}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=tmp_path / "ws",
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    assert "2 packages finished" in built.stdout
    lookup = (
        "from ament_index_python.packages import get_package_share_directory as share;"
        "from ament_index_python.resources import get_resource;"
        "print(share('eg_ros'));print(share('eg_ros_interfaces'));"
        "print(get_resource('rosidl_interfaces', 'eg_ros_interfaces')[0])"
    )
    found = subprocess.run(
        ["bash", "-c", f"source install/setup.bash && python -c \"{lookup}\""],
        cwd=tmp_path / "ws",
        env={**env, "AMENT_PREFIX_PATH": ""},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert found.returncode == 0, found.stderr[-2000:]
    eg_ros, interfaces, interface_list = found.stdout.split("\n", 2)
    workspace = str(tmp_path / "ws" / "install")
    assert eg_ros.startswith(workspace) and interfaces.startswith(workspace)
    assert "action/Explore.action" in interface_list and "msg/WorldInfo.msg" in interface_list
    assert os.path.isfile(Path(interfaces) / "action" / "Explore.action")
