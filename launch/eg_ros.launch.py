"""Start the four eg_ros nodes from one parameter file: ``ros2 launch eg_ros eg_ros.launch.py``.

Arguments: ``params_file`` (default: the installed config/default.yaml), ``namespace``,
``respawn`` (true or false: restart the gridworld, model and empowerment nodes when they die; give
them ``world_record`` and ``model_record`` in the parameter file so that a restart resumes) and
``log_level``. The explorer ends its process after its last step, and the launch then shuts the
graph down: ``ros2 launch`` returns 0, or 1 if the explorer or a node that is not respawned
failed."""

import shutil
import tempfile
from pathlib import Path

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

SERVERS = ("gridworld", "model", "empowerment")
NODES = (*SERVERS, "explorer")
#: Sections of a parameter file that apply to every node (rcl's wildcards).
EVERY_NODE = ("/**", "**")


class NodeFailed(RuntimeError):
    """A node ended with a non-zero exit code: the launch shuts down and returns 1."""


def _on_exit(respawned: bool):
    """What the launch does when a node's process ends."""

    def handle(event, context):
        respawning = respawned and LaunchConfiguration("respawn").perform(context) == "true"
        if respawning and not context.is_shutdown:
            return None  # launch restarts it
        if event.returncode != 0 and not context.is_shutdown:
            raise NodeFailed(f"{event.action.name} exited with code {event.returncode}")
        return [Shutdown(reason=f"{event.action.name} finished")]

    return handle


def node_sections(path: str) -> dict[str, dict]:
    """Each node's parameters in the file at ``path``: its wildcard sections, then its own.

    A section may name a node bare (``gridworld:``) or with a namespace (``/robot1/gridworld:``);
    handing every node its parameters directly makes the same file serve any ``namespace``, where
    rcl would match a bare name to the root namespace only. ValueError naming a bad file."""
    try:
        content = yaml.safe_load(Path(path).read_text())
    except OSError as error:
        raise ValueError(f"params_file {path}: {error.strerror}") from None
    except yaml.YAMLError as error:
        raise ValueError(f"params_file {path} is not valid YAML: {error}") from None
    if not isinstance(content, dict):
        raise ValueError(f"params_file {path}: expected a section per node ({', '.join(NODES)})")
    wildcard: dict = {}
    own: dict[str, dict] = {name: {} for name in NODES}
    for section, body in content.items():
        name = str(section).strip("/").split("/")[-1]
        if str(section) not in EVERY_NODE and name not in NODES:
            raise ValueError(
                f"params_file {path}: section '{section}' is not a node of eg_ros; use "
                f"{', '.join(NODES)} or /**"
            )
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise ValueError(
                f"params_file {path}: section '{section}' needs a 'ros__parameters:' mapping"
            )
        target = wildcard if str(section) in EVERY_NODE else own[name]
        target.update(body["ros__parameters"])
    return {name: {**wildcard, **own[name]} for name in NODES}


def _parameter_files(sections: dict[str, dict]) -> tuple[Path, dict[str, str]]:
    """Each node's parameters in a file of its own, in a new folder; (the folder, each node's
    file).

    launch_ros would write a dict of parameters to a temporary file it never deletes
    (ros2/launch_ros#5): four files in /tmp per launch. These go with the launch's shutdown."""
    folder = Path(tempfile.mkdtemp(prefix="eg_ros_launch_"))
    files = {}
    for name, parameters in sections.items():
        files[name] = str(folder / f"{name}.yaml")
        Path(files[name]).write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}))
    return folder, files


def _graph(context) -> list:
    """The four nodes with their parameters, and what happens when each one ends."""
    sections = node_sections(LaunchConfiguration("params_file").perform(context))
    sections["explorer"] = {**sections["explorer"], "exit_when_done": True}
    folder, files = _parameter_files(sections)
    common = {
        "package": "eg_ros",
        "namespace": LaunchConfiguration("namespace"),
        "output": "screen",
        "arguments": ["--ros-args", "--log-level", LaunchConfiguration("log_level")],
    }
    servers = [
        Node(
            executable=name,
            name=name,
            parameters=[files[name]],
            respawn=LaunchConfiguration("respawn"),
            respawn_delay=1.0,
            **common,
        )
        for name in SERVERS
    ]
    explorer = Node(
        executable="explorer",
        name="explorer",
        parameters=[files["explorer"]],
        **common,
    )
    handlers = [
        RegisterEventHandler(OnProcessExit(target_action=node, on_exit=_on_exit(True)))
        for node in servers
    ]
    handlers.append(
        RegisterEventHandler(OnProcessExit(target_action=explorer, on_exit=_on_exit(False)))
    )
    handlers.append(
        RegisterEventHandler(
            OnShutdown(on_shutdown=lambda event, context: shutil.rmtree(folder, True))
        )
    )
    return [*servers, explorer, *handlers]


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution(
                [FindPackageShare("eg_ros"), "config", "default.yaml"]
            ),
            description="ROS 2 parameter file every node reads (config/*.yaml, or a run's "
            "parameters.yaml)",
        ),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the graph"),
        DeclareLaunchArgument(
            "respawn",
            default_value="false",
            choices=["true", "false"],
            description="restart the gridworld, model and empowerment nodes if they die",
        ),
        DeclareLaunchArgument(
            "log_level",
            default_value="info",
            choices=["debug", "info", "warn", "error", "fatal"],
            description="the nodes' log level",
        ),
    ]
    return LaunchDescription([*arguments, OpaqueFunction(function=_graph)])
