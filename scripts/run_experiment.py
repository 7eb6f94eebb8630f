#!/usr/bin/env python3
"""Run one exploration experiment through the ROS 2 graph and write its results folder.

Starts the four node executables (gridworld, model, empowerment, explorer) as separate processes on
a free ROS_DOMAIN_ID with DDS discovery on this machine only, waits until they serve, shows
progress, and stops them all at the end, on Ctrl-C or when one dies. The results folder holds the
configuration, visitation and action counts (.npy and .csv), every executed transition, a summary
(JSON) and the heat map (PNG). Sets itself up on first use (scripts/bootstrap.py)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

from eg_ros.nodes.executor import exit_with  # noqa: E402
from eg_ros.run.session import main  # noqa: E402

if __name__ == "__main__":
    # The results are written and closed when main returns: end without the interpreter's
    # teardown of numba, scipy and matplotlib.
    exit_with(lambda: main(sys.argv[1:]))
