"""Configuration is defined once (eg_ros.settings): the core's dataclasses, the nodes'
declarations, the options of run_experiment.py, the parameter files and the README's table all
agree with it."""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import pytest

from eg_ros.core.criteria import GainSettings
from eg_ros.core.explorer import ExplorerConfig
from eg_ros.params_files import params_file_text, read_params_file
from eg_ros.reproduction.config_files import shipped_files
from eg_ros.parameters_doc import PARAMETERS_DOC, parameters_document
from eg_ros.settings import NODE_SETTINGS, RUN_FILES, SETTINGS

ROOT = Path(__file__).resolve().parents[1]
CORE_CONFIGS = (ExplorerConfig, GainSettings)


def outside(setting):
    """Values the setting must refuse, next to its range or beside its choices."""
    if setting.choices:
        return ["no_such_" + setting.name, ""]
    if setting.type is bool:
        return [1]
    if setting.type is str:
        return [3]
    values = [math.nan] if setting.type is float else [1.5]
    if setting.positive:
        values += [0, -1]
    if setting.low is not None:
        values.append(setting.low - (1 if setting.type is int else 1e-3))
    if setting.high is not None:
        values.append(setting.high + 1)
    return values


def inside(setting):
    """Values the setting must accept: every choice, both ends of its range, its default."""
    if setting.choices:
        return list(setting.choices)
    values = [setting.default]
    if setting.positive:
        values.append(1e-300 if setting.type is float else 1)
    values += [bound for bound in (setting.low, setting.high) if bound is not None]
    return [setting.type(value) for value in values]


@pytest.mark.parametrize("config", CORE_CONFIGS, ids=lambda c: c.__name__)
def test_core_defaults_and_checks_are_the_settings(config):
    for field in fields(config):
        setting = SETTINGS[field.name]
        assert field.default == setting.default, field.name
        for value in inside(setting):
            assert getattr(config(**{field.name: value}), field.name) == value, (field.name, value)
        for value in outside(setting):
            with pytest.raises(ValueError, match=field.name):
                config(**{field.name: value})


def test_every_node_parameter_and_every_option_is_a_setting():
    assert {name for names in NODE_SETTINGS.values() for name in names} <= set(SETTINGS)
    assert set(RUN_FILES) <= set(SETTINGS)
    for names in NODE_SETTINGS.values():
        assert len(set(names)) == len(names)


def test_run_experiment_options_are_the_settings(tmp_path):
    pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")
    from eg_ros.command_line import OPTIONS
    from eg_ros.run.plan import parse_plan

    plan = parse_plan(["--out", str(tmp_path / "run")])
    assert set(OPTIONS) == {name for names in NODE_SETTINGS.values() for name in names} - set(
        RUN_FILES
    )
    for name in OPTIONS:
        assert plan.settings[name] == SETTINGS[name].default, name
    for field in fields(ExplorerConfig):
        if field.name in OPTIONS:
            assert getattr(plan.config, field.name) == SETTINGS[field.name].default
    given = parse_plan([
        "--out",
        str(tmp_path / "run"),
        "--horizon",
        "2",
        "--wait-timeout",
        "3",
        "--stopping",
        "change",
    ])
    values = (given.settings["horizon"], given.settings["wait_timeout"], given.config.stopping)
    assert values == (2, 3.0, "change")


def test_the_parameters_reference_is_generated_from_the_settings():
    document = (ROOT / PARAMETERS_DOC).read_text()
    assert document == parameters_document(), "regenerate it: python3 -m eg_ros.parameters_doc"
    for setting in SETTINGS.values():
        if any(setting.name in names for names in NODE_SETTINGS.values()):
            assert f"| `{setting.name}` |" in document
    assert PARAMETERS_DOC in (ROOT / "README.md").read_text()


def test_the_shipped_parameter_files_are_generated_from_the_settings():
    files = shipped_files()
    assert sorted(path.stem for path in (ROOT / "config").glob("*.yaml")) == sorted(files)
    for name, (values, header) in files.items():
        path = ROOT / "config" / f"{name}.yaml"
        assert path.read_text() == params_file_text(
            values, header
        ), f"{path} is stale: regenerate with python3 -m eg_ros.reproduction.config_files"
        read = read_params_file(path)
        assert read == {**{n: SETTINGS[n].default for n in read}, **values}
