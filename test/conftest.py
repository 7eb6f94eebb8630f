"""Shared test set-up: the reference implementation beside the tests is importable as a module."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
