"""A run of scripts/run_experiment.py as one frozen, typed plan: its options parsed once (every
node parameter an option, from eg_ros.settings; a parameter file beneath them) and checked before
any process starts."""

from __future__ import annotations

import argparse
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from eg_ros.command_line import OPTIONS, true_or_false
from eg_ros.core.explorer import ExplorerConfig
from eg_ros.core.world import WORLD_PRESETS, World
from eg_ros.run.domains import DOMAIN_IDS
from eg_ros.run.errors import ExperimentError
from eg_ros.params_files import ParamsFileError, read_params_file
from eg_ros.run.supervisor import MAX_RESPAWNS, RESPAWNABLE
from eg_ros.settings import SETTINGS, Value, check, nodes_of
from eg_ros.worlds import make_world

DESCRIPTION = """Run one exploration through the ROS 2 node graph: start the four nodes on a free
ROS_DOMAIN_ID, follow the run, write its results folder."""

#: The parameter file a run writes into its results folder: its effective parameters.
PARAMETERS_NAME = "parameters.yaml"


@dataclass(frozen=True)
class RunPlan:
    """Everything one run does, checked: every node parameter's effective value (``settings``),
    the explorer's configuration, the results folder and how the run is followed (seconds)."""

    settings: Mapping[str, Value]
    config: ExplorerConfig
    out: Path
    params_file: Path | None
    domain_id: int | None
    landscape: bool
    compare_core: bool
    quiet: bool
    start_timeout: float
    stall_timeout: float
    recover_after: float
    remote: tuple[str, ...]
    respawn: bool
    #: The run's world, built once to check the plan: the results read its shape and table.
    world: World = field(compare=False, repr=False)

    @property
    def steps(self) -> int:
        return int(self.settings["steps"])

    @property
    def seed(self) -> int:
        return int(self.settings["seed"])

    def fresh_world(self) -> World:
        """Another copy of the run's world at its start (a second run, the core's, needs its own:
        a world is stateful)."""
        return core_world(self.settings)


def option_help(name: str) -> str:
    setting = SETTINGS[name]
    unit = f", {setting.unit}" if setting.unit else ""
    nodes = ", ".join(nodes_of(name))
    return f"{setting.description} ({setting.rule()}{unit}; {nodes}); default {setting.default!r}"


def build_parser() -> argparse.ArgumentParser:
    """The run script's options: every node parameter, a parameter file, the run's own."""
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
    return parser


def parse_plan(argv: list[str]) -> RunPlan:
    """The plan of the run ``argv`` asks for; ExperimentError naming what is wrong and how to fix
    it (argparse's own exit for an option it cannot read)."""
    options = build_parser().parse_args(argv)
    try:
        given = effective_settings(options)
        settings = {name: check(name, value) for name, value in given.items()}
        config = ExplorerConfig(
            **{name: settings[name] for name in ExplorerConfig.__dataclass_fields__}
        )
        if settings["map_topic"]:
            raise ExperimentError(
                f"--map-topic {settings['map_topic']}: a live map is for the gridworld node alone"
                " (ros2 run eg_ros gridworld --ros-args -p map_topic:=/map); save it with nav2's"
                " map_saver_cli and give run_experiment.py --world FILE.yaml"
            )
        world = core_world(settings)
        config.gain_settings().check_work(
            world.n_actions, world.shape.channel_states(config.support, config.horizon)
        )
    except (ValueError, MemoryError) as error:
        raise ExperimentError(f"{error}") from None
    unknown = sorted(set(options.remote) - set(RESPAWNABLE))
    if unknown:
        raise ExperimentError(
            f"--remote {' '.join(unknown)}: not a node of the graph; use some of "
            f"{', '.join(RESPAWNABLE)}"
        )
    for option in ("start_timeout", "stall_timeout", "recover_after"):
        if not getattr(options, option) > 0:  # NaN too
            raise ExperimentError(
                f"--{option.replace('_', '-')} {getattr(options, option)} must be a positive"
                " number of seconds"
            )
    if options.domain_id is not None and options.domain_id not in DOMAIN_IDS:
        raise ExperimentError(
            f"--domain-id {options.domain_id} must be from 1 to {DOMAIN_IDS[-1]}"
        )
    out = options.out
    if out is None:
        world_name = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(str(settings["world"])).stem)
        name = f"{world_name}_{config.criterion}_T{config.horizon}_seed{config.seed}"
        out = Path("results") / f"{time.strftime('%Y%m%d-%H%M%S')}_{name}"
    if out.exists():
        raise ExperimentError(
            f"results folder {out} already exists; choose another --out (nothing is overwritten)"
        )
    return RunPlan(
        settings=MappingProxyType(settings),
        config=config,
        out=out,
        params_file=options.params_file,
        domain_id=options.domain_id,
        landscape=options.landscape,
        compare_core=options.compare_core,
        quiet=options.quiet,
        start_timeout=options.start_timeout,
        stall_timeout=options.stall_timeout,
        recover_after=options.recover_after,
        remote=tuple(options.remote),
        respawn=options.respawn,
        world=world,
    )


def effective_settings(options: argparse.Namespace) -> dict:
    """Every option's value: given on the command line, else in the parameter file, else its
    default."""
    values = {name: SETTINGS[name].default for name in OPTIONS}
    if options.params_file is not None:
        try:
            values.update(read_params_file(options.params_file))
        except ParamsFileError as error:
            raise ExperimentError(str(error)) from None
    values.update({name: getattr(options, name) for name in OPTIONS if hasattr(options, name)})
    return values


def core_world(settings: Mapping[str, Value]) -> World:
    """The world of a run's ``settings``, at its start."""
    return make_world(
        dict(settings), settings["noise"], settings["lava_reset_after"], settings["seed"]
    )
