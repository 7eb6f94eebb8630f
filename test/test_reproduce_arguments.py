"""reproduce_paper.py refuses arguments that make no sense, naming them: argparse's exit, in
process (the script's process boundary is tested in test_reproduction.py)."""

from __future__ import annotations

import pytest

import reproduce_paper


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--runs", "0"], "--runs 0 must be at least 1"),
        (["--steps", "-3"], "--steps -3 must be at least 1"),
        (["--only", "moon_base"], "unknown experiment(s) moon_base; experiments are open_room"),
        (["--support", "nearby"], "--support 'nearby' is unknown"),
        (["--world", "absent.yaml"], "--world: no map file"),
    ],
)
def test_arguments_that_make_no_sense_are_refused(arguments, message, capsys):
    with pytest.raises(SystemExit) as refused:
        reproduce_paper.parse_arguments(arguments)
    assert refused.value.code == 2
    assert message in capsys.readouterr().err
