"""Start the graph as processes, follow a run, collect its results (used by
scripts/run_experiment.py)."""

from __future__ import annotations

import argparse
import csv
import fcntl
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from eg_ros.core.explorer import ExplorerConfig, explore
from eg_ros.core.world import ACTIONS, WORLD_PRESETS, GridWorld
from eg_ros.params_files import ParamsFileError, params_file_text, read_params_file
from eg_ros.progress import Progress
from eg_ros.settings import NODE_SETTINGS, RUN_FILES, SETTINGS, check, nodes_of
from eg_ros.transition_record import read_transitions, read_try_outs

DOMAIN_IDS = range(1, 102)  # valid ROS 2 domain ids on Linux with the default port mapping


#: Nodes whose state survives a restart: the gridworld's and the model's records, the model's
#: snapshot for the empowerment node, the gridworld's state and history for the explorer.
RESPAWNABLE = ("gridworld", "model", "empowerment", "explorer")
MAX_RESPAWNS = 3
#: The model's durable record of every applied transition, in the results folder.
MODEL_RECORD_NAME = "model_record.sqlite"
#: The gridworld's record of every executed step, so that a restarted gridworld resumes the same
#: world.
WORLD_RECORD_NAME = "world_record.sqlite"
#: The executed steps and states as a rosbag2 bag (sqlite3), written at the end of a run.
BAG_NAME = "bag"


class ExperimentError(RuntimeError):
    """Bad arguments, a missing build, a node that died: the message says which and what to do."""


#: The node parameters run_experiment.py takes as options: all of them but the files it places in
#: the results folder itself.
OPTIONS = tuple(name for name in SETTINGS if nodes_of(name) and name not in RUN_FILES)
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
        description=__doc__,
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
            type=setting.type,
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
    if arguments.domain_id is not None and arguments.domain_id not in DOMAIN_IDS:
        raise ExperimentError(
            f"--domain-id {arguments.domain_id} must be from 1 to {DOMAIN_IDS[-1]}"
        )
    if arguments.out is None:
        name = (
            f"{Path(arguments.world).stem}_{arguments.criterion}_T{arguments.horizon}"
            f"_seed{arguments.seed}"
        )
        arguments.out = Path("results") / f"{time.strftime('%Y%m%d-%H%M%S')}_{name}"
    if arguments.out.exists():
        raise ExperimentError(
            f"results folder {arguments.out} already exists; choose another --out (nothing is "
            "overwritten)"
        )


def make_core_world(arguments: argparse.Namespace) -> GridWorld:
    from eg_ros.worlds import make_world

    return make_world(
        arguments.settings, arguments.noise, arguments.lava_reset_after, arguments.seed
    )


#: Set by a process that holds a domain's lock for a run script it starts: "<domain>:<fd>", the
#: lock's file descriptor passed to the child (``subprocess.Popen(pass_fds=...)``).
INHERITED_LOCK = "EG_ROS_DOMAIN_LOCK"


def claim_domain_id(requested: int | None):
    """A domain id and the lock that keeps other runs of this machine off it while we hold it.

    A requested domain whose lock this process inherited (``INHERITED_LOCK``) is taken over: the
    parent keeps it held from before the child starts until after it ends, so no other run can
    take the domain in between."""
    inherited = os.environ.get(INHERITED_LOCK, "")
    if requested is not None and inherited.startswith(f"{requested}:"):
        handle = os.fdopen(int(inherited.split(":", 1)[1]), "w")
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)  # its own open file: held already
        return requested, handle
    locks = Path(tempfile.gettempdir()) / "eg_ros_domains"
    locks.mkdir(exist_ok=True)
    # Each process starts its search at its own place, so that processes started together do not
    # all contend for the same first domain.
    start = os.getpid() % len(DOMAIN_IDS)
    ordered = list(DOMAIN_IDS[start:]) + list(DOMAIN_IDS[:start])
    candidates = [requested] if requested is not None else ordered
    for domain in candidates:
        handle = open(locks / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return domain, handle
        except BlockingIOError:
            handle.close()
    raise ExperimentError(
        f"ROS_DOMAIN_ID {requested} is in use by another eg_ros run"
        if requested is not None
        else "no free ROS_DOMAIN_ID: too many eg_ros runs on this machine"
    )


def handing_over(domain: int, lock) -> dict[str, str]:
    """The environment entry that lets a run script started with ``pass_fds=(lock.fileno(),)``
    take over ``lock``, this process's claim on ``domain``."""
    return {INHERITED_LOCK: f"{domain}:{lock.fileno()}"}


def node_environment(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # Logs a user can follow with tail -f while the node runs: Python's output and rcutils' log
    # lines go to the log file line by line, not when a buffer fills or the process exits.
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "1"
    # One BLAS thread per node: four nodes on a small machine would otherwise oversubscribe its
    # cores (a multithreaded SVD ran ten times slower than a single-threaded one here).
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(variable, "1")
    return env


def executable(node: str) -> Path:
    """The installed executable of a node, found the way `ros2 run` finds it (ament index)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix("eg_ros"))
    except PackageNotFoundError:
        raise ExperimentError(
            "package eg_ros is not built or not on AMENT_PREFIX_PATH; run "
            "python3 scripts/bootstrap.py (or colcon build --paths . eg_ros_interfaces)"
        ) from None
    path = prefix / "lib" / "eg_ros" / node
    if not path.exists():
        raise ExperimentError(f"{path} is missing: rebuild with python3 scripts/bootstrap.py")
    return path


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it when the orchestrator dies, even by SIGKILL, so no node
    is ever left behind (Linux prctl PR_SET_PDEATHSIG; it survives exec)."""
    import ctypes

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)


#: The nice value of a node whose work lies beside the chain of a step (see Graph.beside_chain).
BESIDE_CHAIN_NICE = 10


def lower_share(pid: int) -> None:
    """Give process ``pid`` (a node of this run) the smaller share of contended cores.

    The node runs in a session of its own (start_new_session), and so, where the kernel groups
    processes by session (autogroup), in a scheduling group of its own, against which a process's
    own nice value counts for nothing: the group's is set. Raising a nice value needs no
    privilege."""
    try:
        with open(f"/proc/{pid}/autogroup", "w") as autogroup:
            autogroup.write(str(BESIDE_CHAIN_NICE))
    except OSError:  # no autogroup (disabled, or not Linux): the process's own nice value counts
        try:
            os.setpriority(os.PRIO_PROCESS, pid, BESIDE_CHAIN_NICE)
        except OSError:
            pass


def beside_chain(server: str | None) -> frozenset[str]:
    """The nodes whose work lies beside the chain of a step when ``server`` ("model",
    "empowerment" or None: the explorer) computes the gains.

    A step runs explorer -> gridworld -> gains server -> explorer. The explorer's part of it is
    short and comes when the others are done; the work it does while they are busy (its gains
    request, its counts) has time to spare, and so has the node that serves no gains (the model
    records, the empowerment node mirrors). On two cores, four processes wake at every step: the
    chain's should run first."""
    served_elsewhere = {"model", "empowerment"} - {server}
    return frozenset(served_elsewhere | ({"explorer"} if server is not None else set()))


@dataclass
class Graph:
    """The node processes of one run; stop() ends every one of them, whatever happened.

    With ``respawn``, a dead node is started again with the same parameters: the gridworld resumes
    its world from its record, the model rebuilds its posterior from its record and catches up from
    the gridworld, the empowerment node resynchronises from the model's snapshot, and the explorer
    continues at the gridworld's step with its counts rebuilt from the gridworld's history. A
    restarted explorer has its start-up parameters again (live changes are lost) and drops a partly
    executed action sequence."""

    folder: Path
    env: dict[str, str]
    respawn: bool = True
    params_file: Path | None = None
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)
    parameters: dict[str, dict] = field(default_factory=dict)
    respawns: dict[str, int] = field(default_factory=dict)
    #: Nodes given the smaller share of contended cores once the graph runs (see beside_chain).
    beside_chain: frozenset[str] = frozenset()
    shares_lowered: bool = False

    def start(self, node: str, parameters: dict) -> None:
        arguments = [str(executable(node)), "--ros-args"]
        if self.params_file is not None:
            arguments += ["--params-file", str(self.params_file)]
        for key, value in parameters.items():
            arguments += ["-p", f"{key}:={json.dumps(value) if isinstance(value, str) else value}"]
        log = open(self.folder / "logs" / f"{node}.log", "a" if node in self.processes else "w")
        self.processes[node] = subprocess.Popen(
            arguments,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        if self.shares_lowered and node in self.beside_chain:
            lower_share(self.processes[node].pid)  # a respawn joins a running graph
        self.parameters[node] = parameters
        (self.folder / "nodes.json").write_text(
            json.dumps(
                {
                    name: {"pid": p.pid, "respawns": self.respawns.get(name, 0), "command": p.args}
                    for name, p in self.processes.items()
                },
                indent=2,
            )
        )

    def lower_shares(self) -> None:
        """Give the nodes beside a step's chain the smaller share of contended cores: once the
        graph serves, as at its start the model's snapshot is on every node's way."""
        self.shares_lowered = True
        for node in sorted(self.beside_chain & self.processes.keys()):
            lower_share(self.processes[node].pid)

    def check_alive(self) -> None:
        for node, process in list(self.processes.items()):
            if process.poll() is None:
                continue
            tail = "\n".join((self.folder / "logs" / f"{node}.log").read_text().splitlines()[-15:])
            if self.respawn and node in RESPAWNABLE and self.respawns.get(node, 0) < MAX_RESPAWNS:
                self.respawns[node] = self.respawns.get(node, 0) + 1
                # A node that ended itself (code > 0) gave its reason in its last log lines.
                why = ""
                if process.returncode > 0:
                    why = "; its last log lines:\n" + "\n".join(tail.splitlines()[-3:])
                print(
                    f"\nnode '{node}' died with exit code {process.returncode}; respawning it "
                    f"({self.respawns[node]} of at most {MAX_RESPAWNS}){why}",
                    file=sys.stderr,
                    flush=True,
                )
                self.start(node, self.parameters[node])
                continue
            why = f"; respawned {self.respawns.get(node, 0)} times already" if self.respawn else ""
            raise ExperimentError(
                f"node '{node}' died with exit code {process.returncode}{why}; its last log "
                f"lines:\n{tail}"
            )

    def stop(self, grace: float = 5.0) -> None:
        for process in self.processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        deadline = time.monotonic() + grace
        for process in self.processes.values():
            try:
                process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def run_files(arguments: argparse.Namespace) -> dict[str, dict]:
    """Per node, the parameters naming files in the results folder (given with -p, never in a
    file)."""
    return {
        "gridworld": {"world_record": str((arguments.out / WORLD_RECORD_NAME).resolve())},
        "model": {"model_record": str((arguments.out / MODEL_RECORD_NAME).resolve())},
        "empowerment": {},
        "explorer": {},
    }


def node_parameters(arguments: argparse.Namespace) -> dict[str, dict]:
    """Every node's effective parameters, by node."""
    files = run_files(arguments)
    return {
        node: {
            **{name: arguments.settings[name] for name in names if name not in RUN_FILES},
            **files[node],
        }
        for node, names in NODE_SETTINGS.items()
    }


def run_experiment(arguments: argparse.Namespace) -> int:
    import rclpy
    from eg_ros.graph_client import GraphClient

    folder: Path = arguments.out
    (folder / "logs").mkdir(parents=True)
    domain, lock = claim_domain_id(arguments.domain_id)
    env = node_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    params_file = folder / PARAMETERS_NAME
    params_file.write_text(
        params_file_text(
            arguments.settings,
            f"The effective parameters of the run in {folder}; repeat it with\n"
            f"python3 scripts/run_experiment.py --params-file {params_file}",
        )
    )
    graph = Graph(
        folder,
        env,
        arguments.respawn,
        params_file,
        beside_chain=beside_chain(arguments.config.gain_settings().criterion_entry.server),
    )
    parameters = run_files(arguments)
    started = time.monotonic()
    from rclpy.signals import SignalHandlerOptions

    # While the graph runs, a signal only asks the run to stop, and the loops below act on it
    # between spins. rclpy's handlers shut the context down and raised KeyboardInterrupt both, so
    # the exit code depended on which came first; and an exception raised inside a spin could leave
    # rclpy's executor waiting for ever at shutdown.
    stop_requests: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _: stop_requests.append(number))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)

    def check_alive() -> None:
        if stop_requests:
            raise Stopped(stop_requests[0])
        graph.check_alive()

    client = None
    try:
        for node in ("gridworld", "model", "empowerment"):
            if node not in arguments.remote:
                graph.start(node, parameters[node])
        client = GraphClient()
        client.wait_ready(
            [
                "execute",
                "probe",
                "model/compute_gains",
                "model/snapshot",
                "empowerment/compute_gains",
            ],
            arguments.start_timeout,
            check_alive,
        )
        if "explorer" not in arguments.remote:
            graph.start("explorer", parameters["explorer"])
        graph.lower_shares()
        ready = time.monotonic()
        threading.Thread(target=import_writers, daemon=True).start()
        display = None if arguments.quiet else Progress(arguments.steps)
        try:
            progress = client.follow(
                arguments.steps,
                check_alive,
                None if display is None else lambda p: display.update(p.steps_done),
            )
        finally:
            if display is not None:
                display.close()
        finished = time.monotonic()
        # A gridworld of this run records into the results folder: read there once it stopped, as
        # the service answers with a message per step (seconds for 50,000 steps).
        transitions = (
            client.transitions(arguments.steps) if "gridworld" in arguments.remote else None
        )
        snapshot = client.snapshot(arguments.steps, check_alive)
        landscape = client.landscape(arguments.horizon) if arguments.landscape else None
    finally:
        if client is not None:
            client.destroy_node()
        rclpy.try_shutdown()
        graph.stop()
        lock.close()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _terminate)
    if stop_requests:
        raise Stopped(stop_requests[0])
    if transitions is None:
        transitions = recorded_steps(folder / WORLD_RECORD_NAME, arguments.steps)
    world = make_core_world(arguments)
    summary = write_results(
        folder,
        arguments,
        world,
        transitions,
        progress,
        snapshot,
        landscape,
        graph.respawns,
        {
            "domain_id": domain,
            "seconds_total": time.monotonic() - started,
            "seconds_exploring": finished - ready,
            "steps_per_second": arguments.steps / max(finished - ready, 1e-9),
            # Per-step latency the explorer measured (since its last start, if it was respawned).
            "step_ms": {
                "p50": progress.step_p50_ms,
                "p99": progress.step_p99_ms,
                "max": progress.step_max_ms,
            },
        },
    )
    if arguments.compare_core:
        core_started = time.monotonic()
        core = explore(make_core_world(arguments), arguments.config, arguments.steps)
        summary["core_seconds"] = time.monotonic() - core_started
        same = core.actions == summary.pop("_actions") and np.array_equal(
            core.visits, summary["_visits"]
        )
        summary["graph_equals_core"] = bool(same)
        (folder / "summary.json").write_text(
            json.dumps({k: v for k, v in summary.items() if not k.startswith("_")}, indent=2)
        )
        if not same:
            print(f"graph and core runs differ: see {folder}", file=sys.stderr)
            return 1
    print(
        f"results in {folder}: {arguments.steps} steps in {finished - ready:.1f} s "
        f"({arguments.steps / max(finished - ready, 1e-9):.0f} steps/s)"
    )
    return 0


def import_writers() -> None:
    """Import the results' writers, whose libraries (matplotlib, rosbags) take most of a second
    to load: run in a thread while the graph explores, it spares the end of the run that wait."""
    import eg_ros.bag  # noqa: F401
    import eg_ros.results  # noqa: F401


def recorded_steps(path: Path, count: int) -> np.ndarray:
    """(count, 4) [state, action, next_state, reset_to] of the first ``count`` steps of a
    record."""
    rows = read_transitions(path)[:count]
    if [row[0] for row in rows] != list(range(count)):
        raise ExperimentError(
            f"the gridworld's record {path} holds {len(rows)} of the {count} steps of the run"
        )
    return np.array([row[1:] for row in rows], dtype=np.int64).reshape(-1, 4)


def write_results(
    folder: Path,
    arguments,
    world: GridWorld,
    transitions: np.ndarray,
    progress,
    snapshot,
    landscape,
    respawns: dict,
    timing: dict,
) -> dict:
    """Write the results folder; returns the summary (with private '_' entries for the caller)."""
    from eg_ros.bag import write_bag
    from eg_ros.results import write_heat_map

    states, actions, next_states, resets = transitions.T
    visits = np.bincount(states, minlength=world.n_states)
    action_counts = np.bincount(actions, minlength=len(ACTIONS))
    if not np.array_equal(visits, np.asarray(progress.visits)):
        raise ExperimentError(
            "the explorer's visitation counts differ from the gridworld's record of transitions"
        )
    config = {
        key: str(value) if isinstance(value, Path) else value
        for key, value in vars(arguments).items()
        if key not in ("config", "settings", *OPTIONS)
    }
    config["settings"] = arguments.settings
    config["explorer_config"] = arguments.config.to_dict()
    config["node_parameters"] = node_parameters(arguments)
    (folder / "config.json").write_text(json.dumps(config, indent=2))
    np.save(folder / "visits.npy", visits)
    np.save(folder / "action_counts.npy", action_counts)
    np.save(folder / "transitions.npy", transitions)
    with open(folder / "visits.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["state", "x", "y", "lava", "visits"])
        for s, (x, y) in enumerate(world.grid.cells):
            writer.writerow([s, int(x), int(y), int(world.grid.lava[s]), int(visits[s])])
    with open(folder / "action_counts.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["action", "count"])
        writer.writerows([name, int(count)] for name, count in zip(ACTIONS, action_counts))
    with open(folder / "transitions.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["step", "state", "action", "next_state", "reset_to"])
        writer.writerows([k, *map(int, row)] for k, row in enumerate(transitions))
    if landscape is not None:
        np.save(folder / "empowerment_landscape.npy", landscape)
    start = int(transitions[0, 0]) if len(transitions) else world.state
    write_bag(
        folder / BAG_NAME,
        transitions,
        world.grid,
        start,
        read_try_outs(folder / MODEL_RECORD_NAME),
    )
    write_heat_map(
        world.grid,
        visits,
        folder / "visitation.png",
        f"{arguments.criterion} T={arguments.horizon}, {Path(world.grid.name).name},"
        f" {len(states)} steps",
    )
    summary = {
        "steps": int(len(states)),
        "world": world.grid.name,
        "criterion": arguments.criterion,
        "horizon": arguments.horizon,
        "objective": arguments.objective,
        "seed": arguments.seed,
        "lava_entries": world.shape.trap_entries(states, next_states),
        "resets": int(np.sum(resets >= 0)),
        "states_visited": int(np.count_nonzero(visits)),
        "n_states": world.n_states,
        "model_transitions": int(snapshot["sequence"]),
        "model_observations": int(snapshot["total"]),
        **timing,
    }
    recorded = np.array(
        [row[1:] for row in read_transitions(folder / MODEL_RECORD_NAME)], dtype=np.int64
    ).reshape(-1, 4)
    if not np.array_equal(recorded, transitions):
        raise ExperimentError(
            f"the model's record ({len(recorded)} transitions) differs from the gridworld's "
            f"{len(transitions)} executed steps"
        )
    summary["recorded_transitions"] = int(len(recorded))
    summary["respawns"] = dict(respawns)
    if summary["model_transitions"] != summary["steps"]:
        raise ExperimentError(
            f"the model holds {summary['model_transitions']} transitions for {summary['steps']} "
            "executed steps"
        )
    per_step = arguments.samples if arguments.config.learns_try_outs else 1
    if summary["model_observations"] != per_step * summary["steps"]:
        raise ExperimentError(
            f"the model learnt {summary['model_observations']} observations from "
            f"{summary['steps']} steps; {per_step} per step were due"
        )
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    summary["_actions"], summary["_visits"] = [int(a) for a in actions], visits
    return summary


class Stopped(Exception):
    """A signal asked the run to stop while the graph ran (args[0]: its number)."""


class Terminated(Exception):
    """SIGTERM (a `timeout`, a job scheduler, `kill`): stop the graph on the way out, as for
    Ctrl-C."""


def _terminate(*_) -> None:
    raise Terminated()


def main(argv: list[str]) -> int:
    """The command line of scripts/run_experiment.py (also ``python -m eg_ros.orchestration`` once
    set up)."""
    signal.signal(signal.SIGTERM, _terminate)
    try:
        arguments = parse_arguments(argv)
        return run_experiment(arguments)
    except ExperimentError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except TimeoutError as error:  # a service or the model that never came: the graph failed
        print(f"error: {error}", file=sys.stderr)
        return 1
    except Stopped as stopped:
        said = "interrupted" if stopped.args[0] == signal.SIGINT else "terminated"
        print(f"\n{said}: every node was stopped", file=sys.stderr)
        return 128 + stopped.args[0]
    except KeyboardInterrupt:
        print("\ninterrupted: every node was stopped", file=sys.stderr)
        return 130
    except Terminated:
        print("\nterminated: every node was stopped", file=sys.stderr)
        return 128 + signal.SIGTERM


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
