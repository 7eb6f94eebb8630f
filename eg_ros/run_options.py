"""The command line of scripts/run_experiment.py: every node parameter an option (from
eg_ros.settings), a parameter file beneath them, all checked before any process starts."""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from eg_ros.core.explorer import ExplorerConfig
from eg_ros.core.world import WORLD_PRESETS, World
from eg_ros.domains import DOMAIN_IDS
from eg_ros.params_files import ParamsFileError, read_params_file
from eg_ros.run_errors import ExperimentError
from eg_ros.command_line import OPTIONS, true_or_false
from eg_ros.settings import SETTINGS, check, nodes_of
from eg_ros.supervisor import MAX_RESPAWNS, RESPAWNABLE

DESCRIPTION = """Run one exploration through the ROS 2 node graph: start the four nodes on a free
ROS_DOMAIN_ID, follow the run, write its results folder."""


#: The parameter file a run writes into its results folder: its effective parameters.
PARAMETERS_NAME = "parameters.yaml"


def option_help(name: str) -> str:
    setting = SETTINGS[name]
    unit = f", {setting.unit}" if setting.unit else ""
    nodes = ", ".join(nodes_of(name))
    return f"{setting.description} ({setting.rule()}{unit}; {nodes}); default {setting.default!r}"


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="run_experiment.py",
        description=DESCRIPTION,
        epilog=f"built-in worlds: {', '.join(WORLD_PRESETS)}",
    )
    parser.add_argument(
        "--params-file",
        type=Path,
        default=None,
        help=(
            "a ROS 2 parameter file of the graph (config/*.yaml, or a results folder's "
            f"{PARAMETERS_NAME}); options given here override it"
        ),
    )
    for name in OPTIONS:
        setting = SETTINGS[name]
        parser.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            type=true_or_false if setting.type is bool else setting.type,
            default=argparse.SUPPRESS,
            metavar=setting.type.__name__.upper(),
            help=option_help(name),
        )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results folder (default results/<name>); must not exist",
    )
    parser.add_argument(
        "--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one)"
    )
    parser.add_argument(
        "--landscape", action="store_true", help="also record the empowerment landscape at the end"
    )
    parser.add_argument(
        "--compare-core",
        action="store_true",
        help="also run the in-process core with the same settings and check the graph matched it",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument(
        "--start-timeout", type=float, default=60.0, help="seconds to wait for the nodes to serve"
    )
    parser.add_argument(
        "--stall-timeout",
        type=float,
        default=300.0,
        help=(
            "end the run (exit 1, naming the stall, the nodes' last log lines and where each"
            " waits) when the explorer reports no progress for this many seconds while not paused"
            " (default 300)"
        ),
    )
    parser.add_argument(
        "--recover-after",
        type=float,
        default=30.0,
        help=(
            "when the explorer reports no progress for this many seconds while not paused,"
            " restart the nodes that a newly joining process cannot reach (frozen, or not"
            " discovered), as if they had died; again after as many seconds more (default 30)"
        ),
    )
    parser.add_argument(
        "--remote",
        nargs="+",
        default=[],
        metavar="NODE",
        help=(
            "nodes this script does not start because they run on another host (e.g. "
            "empowerment): it waits for their services instead"
        ),
    )
    parser.add_argument(
        "--no-respawn",
        dest="respawn",
        action="store_false",
        help=(
            f"end the run when a node dies instead of restarting it (at most {MAX_RESPAWNS} times "
            "each)"
        ),
    )
    arguments = parser.parse_args(argv)
    check_arguments(arguments)
    return arguments


def effective_settings(arguments: argparse.Namespace) -> dict:
    """Every option's value: given on the command line, else in the parameter file, else its
    default."""
    values = {name: SETTINGS[name].default for name in OPTIONS}
    if arguments.params_file is not None:
        try:
            values.update(read_params_file(arguments.params_file))
        except ParamsFileError as error:
            raise ExperimentError(str(error)) from None
    values.update({name: getattr(arguments, name) for name in OPTIONS if hasattr(arguments, name)})
    return values


def check_arguments(arguments: argparse.Namespace) -> None:
    """Refuse settings that make no sense before any process starts."""
    try:
        arguments.settings = effective_settings(arguments)
        for name, value in arguments.settings.items():
            setattr(arguments, name, check(name, value))
        arguments.config = ExplorerConfig(
            **{
                name: arguments.settings[name]
                for name in ExplorerConfig.__dataclass_fields__
                if name in arguments.settings
            }
        )
        if arguments.settings["map_topic"]:
            raise ExperimentError(
                f"--map-topic {arguments.settings['map_topic']}: a live map is for the gridworld"
                " node alone (ros2 run eg_ros gridworld --ros-args -p map_topic:=/map); save it"
                " with nav2's map_saver_cli and give run_experiment.py --world FILE.yaml"
            )
        world = make_core_world(arguments)
        config = arguments.config
        config.gain_settings().check_work(
            world.n_actions, world.shape.channel_states(config.support, config.horizon)
        )
    except (ValueError, MemoryError) as error:
        raise ExperimentError(f"{error}") from None
    unknown = sorted(set(arguments.remote) - set(RESPAWNABLE))
    if unknown:
        raise ExperimentError(
            f"--remote {' '.join(unknown)}: not a node of the graph; use some of "
            f"{', '.join(RESPAWNABLE)}"
        )
    for option in ("start_timeout", "stall_timeout", "recover_after"):
        if not getattr(arguments, option) > 0:  # NaN too
            raise ExperimentError(
                f"--{option.replace('_', '-')} {getattr(arguments, option)} must be a positive"
                " number of seconds"
            )
    if arguments.domain_id is not None and arguments.domain_id not in DOMAIN_IDS:
        raise ExperimentError(
            f"--domain-id {arguments.domain_id} must be from 1 to {DOMAIN_IDS[-1]}"
        )
    if arguments.out is None:
        world = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(arguments.world).stem)
        name = f"{world}_{arguments.criterion}_T{arguments.horizon}_seed{arguments.seed}"
        arguments.out = Path("results") / f"{time.strftime('%Y%m%d-%H%M%S')}_{name}"
    if arguments.out.exists():
        raise ExperimentError(
            f"results folder {arguments.out} already exists; choose another --out (nothing is "
            "overwritten)"
        )


def make_core_world(arguments: argparse.Namespace) -> World:
    from eg_ros.worlds import make_world

    return make_world(
        arguments.settings, arguments.noise, arguments.lava_reset_after, arguments.seed
    )
