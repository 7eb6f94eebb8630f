#!/usr/bin/env python3
"""Run the test suite: sets eg_ros up if needed (scripts/bootstrap.py), then pytest on test/.

Extra arguments go to pytest; test files or folders named among them run instead of all of test/.
DDS discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set); every
graph the tests start gets its own ROS_DOMAIN_ID.

The tests run on one pytest-xdist worker per core (``-n N`` chooses, ``-n 0`` runs them in this
process); a file's tests that start processes (marker ``process``) stay on one worker. ``--quick``
runs only the tests that start no process and leaves out the long reference comparisons (marker
``slow``).

The set-up also builds the launch packages the launch tests need, where ROS 2's do not import
(scripts/launch_packages.py), before the first test.

``--with-load N`` keeps N cores busy (one ``while True: pass`` process each) for the whole run: the
suite must pass on a shared machine too."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    import pytest

    os.chdir(ROOT)
    arguments = sys.argv[1:]
    load = 0
    if "--with-load" in arguments:
        at = arguments.index("--with-load")
        if at + 1 >= len(arguments) or not arguments[at + 1].isdigit():
            raise SystemExit(
                "--with-load needs a number of cores to keep busy, e.g. --with-load 1"
            )
        load = int(arguments.pop(at + 1))
        arguments.pop(at)
    selection = []
    quick = "--quick" in arguments
    if quick:
        arguments.remove("--quick")
        selection = ["-m", "not process and not slow"]
    if not any(a == "-n" or a.startswith(("-n=", "--numprocesses")) for a in arguments):
        selection += ["-n", str(len(os.sched_getaffinity(0)))]
    # Test files or folders named on the command line replace the whole suite (test/).
    named = any(
        Path(argument.split("::")[0]).exists()
        for argument in arguments
        if not argument.startswith("-")
    )
    from cpu_load import busy_cores

    if not quick and (not named or any("test_launch" in a for a in arguments)):
        import launch_packages

        try:
            launch_packages.launch_environment(dict(os.environ), bootstrap.log)
        except launch_packages.LaunchBuildError as error:
            print(f"eg_ros set-up failed: {error}", file=sys.stderr)
            raise SystemExit(2) from None
    with busy_cores(load):
        code = pytest.main(
            [
                "-q",
                "-p",
                "no:cacheprovider",
                "--dist",
                "loadgroup",
                *selection,
                *([] if named else ["test"]),
                *arguments,
            ]
        )
    # pytest's "no tests collected" (5) is a failure here: a green run must have tested something.
    raise SystemExit(1 if code == 5 else int(code))
