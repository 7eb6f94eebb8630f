"""ROS 2 parameter files (``--ros-args --params-file``) of the graph: read, write, and the shipped
files of the graph.

A file has a section per node (``gridworld:``, ``model:``, ... or ``/**:`` for every node), each
with a ``ros__parameters`` mapping, as rcl reads it. ``run_experiment.py --params-file`` reads the
same files, and a run writes its effective parameters as one (``parameters.yaml`` in its results
folder), so a run can be repeated from it. ``python3 -m eg_ros.reproduction.config_files`` writes
the shipped files into ``config/``."""

from __future__ import annotations

from pathlib import Path

import yaml

from eg_ros.core.ros_map import read_yaml
from eg_ros.settings import NODE_SETTINGS, RUN_FILES, SETTINGS, Value

#: Sections that apply to every node (rcl's wildcards).
EVERY_NODE = ("/**", "**")


class ParamsFileError(ValueError):
    """A parameter file that cannot be used: the message names the file, the entry and the fix."""


def read_params_file(path: Path) -> dict[str, Value]:
    """The settings a parameter file gives, by name, checked; ParamsFileError naming what is wrong.

    A value given to several nodes must agree: the graph has one world, one seed, ...
    """
    content = read_yaml(Path(path), f"the parameter file {path}", ParamsFileError)
    if not isinstance(content, dict):
        raise ParamsFileError(
            f"{path}: expected a section per node ({', '.join(NODE_SETTINGS)} or /**), "
            "each with ros__parameters"
        )
    values: dict[str, Value] = {}
    given_by: dict[str, str] = {}
    for section, body in content.items():
        node = str(section).lstrip("/") if str(section) not in EVERY_NODE else "/**"
        if node != "/**" and node not in NODE_SETTINGS:
            raise ParamsFileError(
                f"{path}: section '{section}' is not a node of the graph; use "
                f"{', '.join(NODE_SETTINGS)} or /**"
            )
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise ParamsFileError(
                f"{path}: section '{section}' needs a 'ros__parameters:' mapping"
            )
        known = _node_parameters() if node == "/**" else NODE_SETTINGS[node]
        for name, value in body["ros__parameters"].items():
            if name not in known:
                raise ParamsFileError(
                    f"{path}: '{name}' is not a parameter of {node}; its parameters are "
                    f"{', '.join(sorted(known))}"
                )
            if name in RUN_FILES:
                raise ParamsFileError(
                    f"{path}: '{name}' is set by run_experiment.py inside the results "
                    "folder; remove it from the file"
                )
            setting = SETTINGS[name]
            if setting.type is float and isinstance(value, int) and not isinstance(value, bool):
                raise ParamsFileError(
                    f"{path}: {node} {name}: {value} is an integer, and ROS parameters are "
                    f"typed; write {float(value)}"
                )
            try:
                value = setting.check(value)
            except ValueError as error:
                raise ParamsFileError(f"{path}: {node}: {error}") from None
            if name in values and values[name] != value:
                raise ParamsFileError(
                    f"{path}: {name} is {values[name]!r} for {given_by[name]} but {value!r} "
                    f"for {node}; the nodes of one graph must agree"
                )
            values[name], given_by[name] = value, node
    return values


def _node_parameters() -> set[str]:
    return {name for names in NODE_SETTINGS.values() for name in names}


def params_file_text(values: dict[str, Value], header: str = "") -> str:
    """A parameter file giving every node its parameters, from ``values`` or the defaults; paths
    that a run derives from its results folder are left out."""
    sections = {
        node: {
            "ros__parameters": {
                name: values.get(name, SETTINGS[name].default)
                for name in names
                if name not in RUN_FILES
            }
        }
        for node, names in NODE_SETTINGS.items()
    }
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comment + yaml.safe_dump(sections, sort_keys=False, default_flow_style=False)
