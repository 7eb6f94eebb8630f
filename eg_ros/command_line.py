"""The run script's options for the node parameters, and the command line that sets given values:
one derivation from the settings table, for the run script and for whatever starts it."""

from __future__ import annotations

import argparse

from eg_ros.settings import RUN_FILES, SETTINGS, nodes_of

#: The node parameters run_experiment.py takes as options: all of them but the files it places in
#: the results folder itself.
OPTIONS = tuple(name for name in SETTINGS if nodes_of(name) and name not in RUN_FILES)


def true_or_false(text: str) -> bool:
    """A bool option's value: true or false (also 1, 0, yes, no), in any case."""
    answer = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}
    if text.strip().lower() not in answer:
        raise argparse.ArgumentTypeError(f"{text!r} is not true or false")
    return answer[text.strip().lower()]


def option_arguments(values: dict) -> list[str]:
    """The command line that sets each of the settings ``values`` ({name: value}, names of
    OPTIONS): what parse_arguments reads back as the same values."""
    unknown = sorted(set(values) - set(OPTIONS))
    if unknown:
        raise ValueError(f"not options of run_experiment.py: {', '.join(unknown)}")
    arguments = []
    for name, value in values.items():
        text = ("true" if value else "false") if isinstance(value, bool) else repr(value)
        arguments += ["--" + name.replace("_", "-"), value if isinstance(value, str) else text]
    return arguments
