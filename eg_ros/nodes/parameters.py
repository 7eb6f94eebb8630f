"""Node parameters declared from the one definition of every setting (eg_ros.settings)."""

from __future__ import annotations

from typing import Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from eg_ros.settings import NODE_SETTINGS, SETTINGS, Setting, Value


def descriptor(setting: Setting) -> ParameterDescriptor:
    """The setting's ROS descriptor: description, allowed values in words, read-only unless live.
    Ranges stay out of it: the setting's own check refuses a value with a message that says what it
    must be."""
    unit = f" ({setting.unit})" if setting.unit else ""
    return ParameterDescriptor(
        description=setting.description + unit,
        read_only=not setting.live,
        additional_constraints=setting.rule(),
    )


def declare_settings(
    node: Node, node_name: str | None = None, on_change: Callable[[list], None] | None = None
) -> dict[str, Value]:
    """Declare the node's parameters and check their values; returns them by name, a dict that
    every accepted change updates (the one way a node reads its parameters) before it calls
    ``on_change`` with the changed parameters. ValueError at start (naming the parameter and what
    it must be); at run time a bad value is refused with that reason."""
    names = NODE_SETTINGS[node_name or node.get_name()]
    for name in names:
        node.declare_parameter(name, SETTINGS[name].default, descriptor(SETTINGS[name]))
    values = {name: SETTINGS[name].check(node.get_parameter(name).value) for name in names}

    def refuse_bad_values(parameters) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name in SETTINGS:
                try:
                    SETTINGS[parameter.name].check(parameter.value)
                except ValueError as error:
                    return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def keep_current(parameters) -> None:
        for parameter in parameters:
            if parameter.name in values:
                values[parameter.name] = SETTINGS[parameter.name].check(parameter.value)
        # Here, not in a post-set callback of the node's own: rclpy calls those newest first,
        # before this one would have updated the values.
        if on_change is not None:
            on_change(parameters)

    node.add_on_set_parameters_callback(refuse_bad_values)
    node.add_post_set_parameters_callback(keep_current)
    return values
