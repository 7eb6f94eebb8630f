"""Shared test set-up: the helpers beside the tests (the reference implementation, two_hosts) and
the scripts' modules (bootstrap, cpu_load) are importable as modules."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "scripts")]
