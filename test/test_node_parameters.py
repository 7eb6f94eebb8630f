"""The nodes declare their parameters from eg_ros.settings and read the shipped parameter files, as
`ros2 run eg_ros <node> --ros-args --params-file <file>` does. In process, on a private rclpy
Context."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

rclpy = pytest.importorskip(
    "rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2"
)

from rclpy.parameter import Parameter  # noqa: E402

from eg_ros.nodes.empowerment_node import EmpowermentNode  # noqa: E402
from eg_ros.nodes.explorer_node import ExplorerNode  # noqa: E402
from eg_ros.nodes.gridworld_node import GridworldNode  # noqa: E402
from eg_ros.nodes.model_node import ModelNode  # noqa: E402
from eg_ros.run.domains import claim_domain_id  # noqa: E402
from eg_ros.params_files import read_params_file  # noqa: E402
from eg_ros.settings import NODE_SETTINGS, SETTINGS, Setting  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NODES = {
    "gridworld": GridworldNode,
    "model": ModelNode,
    "empowerment": EmpowermentNode,
    "explorer": ExplorerNode,
}


def context_with(arguments: list[str]):
    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(args=arguments, context=context, domain_id=domain)
    return context, lock


@pytest.fixture
def context():
    context, lock = context_with([])
    yield context
    rclpy.shutdown(context=context)
    lock.close()


def refused_value(setting: Setting):
    """A value of the parameter's own type that the setting refuses."""
    if setting.choices:
        return "no_such_" + setting.name
    if setting.type is float:
        return math.nan if setting.positive else setting.low - 1.0
    return int(setting.low) - 1


@pytest.mark.parametrize("name", NODES)
def test_a_node_declares_its_settings_and_refuses_what_they_refuse(context, name):
    # The others learn the world from the gridworld's latched map.
    gridworld = GridworldNode(context=context) if name != "gridworld" else None
    node = NODES[name](context=context)
    try:
        declared = set(node._parameters) - {
            "use_sim_time",
            "start_type_description_service",
        }  # rclpy's own
        assert declared == set(NODE_SETTINGS[name])
        for parameter in NODE_SETTINGS[name]:
            setting = SETTINGS[parameter]
            descriptor = node.describe_parameter(parameter)
            assert node.get_parameter(parameter).value == setting.default, parameter
            assert descriptor.read_only == (not setting.live), parameter
            assert descriptor.description.startswith(setting.description), parameter
            assert descriptor.additional_constraints == setting.rule(), parameter
            # A bool has no value of its own type to refuse.
            refusable = setting.type is not bool and (setting.choices or setting.type is not str)
            if setting.live and refusable:
                before = node.get_parameter(parameter).value
                result = node.set_parameters([Parameter(parameter, value=refused_value(setting))])[
                    0
                ]
                assert not result.successful and parameter in result.reason, (
                    parameter,
                    result.reason,
                )
                assert node.get_parameter(parameter).value == before
    finally:
        node.destroy_node()
        if gridworld is not None:
            gridworld.destroy_node()


@pytest.mark.parametrize("path", sorted((ROOT / "config").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_nodes_take_their_parameters_from_a_shipped_file(path):
    values = read_params_file(path)
    context, lock = context_with(["--ros-args", "--params-file", str(path)])
    nodes = []
    try:
        for name, node_class in NODES.items():  # the gridworld first: the others learn its map
            nodes.append(node_class(context=context))
            for parameter in NODE_SETTINGS[name]:
                if parameter in values:
                    assert nodes[-1].get_parameter(parameter).value == values[parameter], (
                        name,
                        parameter,
                    )
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
        lock.close()


def test_the_parameter_files_are_installed_where_ros2_finds_them():
    from ament_index_python.packages import get_package_share_directory

    installed = Path(get_package_share_directory("eg_ros")) / "config"
    shipped = sorted((ROOT / "config").glob("*.yaml"))
    assert shipped and [p.name for p in sorted(installed.glob("*.yaml"))] == [
        p.name for p in shipped
    ]
    for path in shipped:
        assert (installed / path.name).read_text() == path.read_text()


@pytest.mark.parametrize("name", ["model", "empowerment", "explorer"])
def test_a_node_waiting_for_its_map_serves_its_parameters_meanwhile(context, name):
    import time

    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    node = NODES[name](context=context)  # no gridworld: no map comes
    asker = rclpy.create_node("asker", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(asker)
    try:
        client = asker.create_client(GetParameters, f"/{name}/get_parameters")
        names = list(NODE_SETTINGS[name][:2])
        future = client.call_async(GetParameters.Request(names=names))
        deadline = time.monotonic() + 30
        while not future.done():
            assert time.monotonic() < deadline, "no answer while the node waits for its map"
            executor.spin_once(timeout_sec=0.1)
        values = [value.type for value in future.result().values]
        assert len(values) == 2 and 0 not in values  # both set (PARAMETER_NOT_SET is 0)
        still_waiting = {
            "model": lambda: not hasattr(node, "model"),
            "empowerment": lambda: not hasattr(node, "grid"),
            "explorer": lambda: node.grid is None,
        }[name]
        assert still_waiting()
    finally:
        executor.shutdown()
        asker.destroy_node()
        node.destroy_node()


def test_an_accepted_change_is_in_the_values_before_the_node_reacts_to_it(context):
    from eg_ros.nodes.parameters import declare_settings

    node = rclpy.create_node("model", context=context)
    try:
        seen = []
        values = declare_settings(
            node, "model", on_change=lambda changed: seen.append(values["wait_timeout"])
        )
        assert values["wait_timeout"] == SETTINGS["wait_timeout"].default
        assert node.set_parameters([Parameter("wait_timeout", value=3.0)])[0].successful
        assert values["wait_timeout"] == 3.0 and seen == [3.0]
        refused = node.set_parameters([Parameter("wait_timeout", value=-1.0)])[0]
        assert not refused.successful and values["wait_timeout"] == 3.0 and seen == [3.0]
    finally:
        node.destroy_node()
