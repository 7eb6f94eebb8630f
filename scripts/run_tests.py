#!/usr/bin/env python3
"""Run the test suite: sets eg_ros up if needed (scripts/bootstrap.py), then pytest on test/.

Extra arguments go to pytest. DDS discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unless set); every graph the tests start gets its own ROS_DOMAIN_ID.
"""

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
    code = pytest.main(["-q", "-p", "no:cacheprovider", "test", *sys.argv[1:]])
    # pytest's "no tests collected" (5) is a failure here: a green run must have tested something.
    raise SystemExit(1 if code == 5 else int(code))
