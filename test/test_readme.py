"""The README's core example runs and prints what its comments claim."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np


def test_readme_core_example_runs():
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    example = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len(example.strip().splitlines()) <= 12
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        exec(compile(example, "README example", "exec"), {})
    printed = output.getvalue()
    value = float(re.search(r"E\^2\(centre\) = ([0-9.]+)", printed).group(1))
    assert abs(value - np.log(12)) < 1e-9
    assert "states visited:" in printed
