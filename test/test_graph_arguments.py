"""Every setting of a study's run reaches the graph: the graph run's command line is derived from
the settings table, and reads back as the same settings in every node's parameters."""

from __future__ import annotations

import pytest

from eg_ros.core.explorer import ExplorerConfig
from eg_ros.reproduction.runner import RunSpec, graph_arguments
from eg_ros.run.plan import parse_plan
from eg_ros.run.results import node_parameters
from eg_ros.settings import SETTINGS, check


def another_value(name: str):
    """A valid value of setting ``name`` other than its default."""
    setting = SETTINGS[name]
    default = setting.default
    if setting.choices:
        tries = [c for c in setting.choices if c != default]
    elif isinstance(default, bool):
        tries = [not default]
    elif isinstance(default, int):
        tries = [default + 1, default - 1]
    else:
        tries = [default * 2, default / 2, default + 0.5]
    for value in tries:
        try:
            return check(name, value)
        except ValueError:
            continue
    raise AssertionError(f"no valid value of {name} other than {default!r} among {tries}")


def test_every_explorer_setting_of_a_study_run_reaches_the_nodes_that_read_it(tmp_path):
    fields = [name for name in ExplorerConfig.__dataclass_fields__ if name != "seed"]
    settings = {name: another_value(name) for name in fields}
    # A horizon other than the default whose channels stay small.
    settings.update(criterion="pe", horizon=2)
    spec = RunSpec(
        "probe", "open_room", "every setting", settings, seed=7, steps=30,
        engine="graph", noise='{"up": 0.3}',
    )  # fmt: skip
    assert all(settings[name] != SETTINGS[name].default for name in fields)
    plan = parse_plan([*graph_arguments(spec), "--out", str(tmp_path / "run")])
    assert plan.config == spec.config()
    world = (plan.settings["world"], plan.steps, plan.settings["noise"])
    assert world == ("open_room", 30, '{"up": 0.3}')
    parameters = node_parameters(plan)
    for name in fields:
        readers = [node for node, values in parameters.items() if name in values]
        assert readers, f"{name}: no node of the graph reads it"
        assert all(parameters[node][name] == settings[name] for node in readers), name


def test_a_bool_option_reads_false_as_false():
    for text, value in (("false", False), ("True", True), ("0", False)):
        assert parse_plan(["--warm-start", text]).settings["warm_start"] is value
    with pytest.raises(SystemExit):
        parse_plan(["--warm-start", "maybe"])
