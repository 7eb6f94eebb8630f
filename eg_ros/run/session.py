"""One run's graph session: start the nodes as processes, follow the run, stop them, and hand the
records to the results writer (scripts/run_experiment.py, ``python -m eg_ros.run``)."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from eg_ros.core.explorer import explore
from eg_ros.run.domains import claim_domain_id, node_environment
from eg_ros.run.errors import ExperimentError
from eg_ros.params_files import params_file_text
from eg_ros.run.plan import PARAMETERS_NAME, RunPlan, parse_plan
from eg_ros.run.progress import Progress
from eg_ros.run.results import (
    WORLD_RECORD_NAME,
    import_writers,
    recorded_steps,
    run_files,
    write_results,
    write_summary,
)
from eg_ros.run.shm_ports import replaced_ports
from eg_ros.run.summary import RunTiming
from eg_ros.run.supervisor import Graph, beside_chain
from eg_ros.stacks import answer_stack_requests

#: Seconds a node has to answer a newcomer's request once the run stalled: far above a healthy
#: answer (milliseconds), so that a node busy in one long computation is not taken for the fault.
ANSWER_WAIT = 10.0


def run_experiment(plan: RunPlan) -> int:
    """Run ``plan`` through the graph: 0 once its results are written (1 where --compare-core
    found the graph apart from the core)."""
    import rclpy
    from eg_ros.run.graph_client import GraphClient, StalledError

    folder: Path = plan.out
    (folder / "logs").mkdir(parents=True)
    domain, lock = claim_domain_id(plan.domain_id)
    env = node_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    params_file = folder / PARAMETERS_NAME
    params_file.write_text(
        params_file_text(
            plan.settings,
            f"The effective parameters of the run in {folder}; repeat it with\n"
            f"python3 scripts/run_experiment.py --params-file {params_file}",
        )
    )
    graph = Graph(
        folder,
        env,
        plan.respawn,
        params_file,
        beside_chain=beside_chain(plan.config.gain_settings().criterion_entry.server),
    )
    parameters = run_files(plan)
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

    def recover() -> None:
        restart_unreachable(graph, plan.recover_after, check_alive)

    client = None
    try:
        # The explorer starts with its servers: it waits for them itself (await_services), and
        # started once they serve it spent seconds more on its own start and discovery. So it may
        # be exploring before this script sees every service: the exploring time counts from here.
        launched = time.monotonic()
        for node in ("gridworld", "model", "empowerment", "explorer"):
            if node not in plan.remote:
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
            plan.start_timeout,
            check_alive,
            # Only once a node was respawned: a first start may be slow, and a respawn joining a
            # graph is what newcomers failed at.
            lambda: recover() if graph.respawns or graph.restarts else None,
            plan.recover_after,
        )
        graph.lower_shares()
        threading.Thread(target=import_writers, daemon=True).start()
        display = None if plan.quiet else Progress(plan.steps)
        try:
            progress = client.follow(
                plan.steps,
                check_alive,
                None if display is None else lambda p: display.update(p.steps_done),
                plan.stall_timeout,
                recover,
                plan.recover_after,
            )
        except StalledError as error:
            tails = graph.log_tails()
            raise StalledError(
                f"{error}; the nodes' last log lines:\n{tails}\nwhere each node waits:\n"
                f"{graph.stacks()}"
            ) from None
        finally:
            if display is not None:
                display.close()
        finished = time.monotonic()
        # A gridworld of this run records into the results folder: read there once it stopped, as
        # the service answers with a message per step (seconds for 50,000 steps).
        transitions = (
            client.transitions(plan.steps) if "gridworld" in plan.remote else None
        )
        snapshot = client.snapshot(
            plan.steps, check_alive, recover=recover, recover_after=plan.recover_after
        )
        landscape = None
        if plan.landscape:
            try:
                landscape = client.landscape(plan.config.horizon)
            except RuntimeError as refused:  # an optional measure: the run's results stay
                landscape = str(refused)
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
        transitions = recorded_steps(folder / WORLD_RECORD_NAME, plan.steps)
    summary = write_results(
        folder,
        plan,
        transitions,
        progress,
        snapshot,
        landscape,
        {"respawns": graph.respawns, "restarts": graph.restarts},
        RunTiming(
            domain_id=domain,
            seconds_total=time.monotonic() - started,
            seconds_exploring=finished - launched,
            steps_per_second=plan.steps / max(finished - launched, 1e-9),
            explorer_steps_per_second=progress.steps_per_second,
            step_ms={
                "p50": progress.step_p50_ms,
                "p99": progress.step_p99_ms,
                "max": progress.step_max_ms,
            },
        ),
    )
    if plan.compare_core:
        core_started = time.monotonic()
        core = explore(plan.fresh_world(), plan.config, plan.steps)
        summary.core_seconds = time.monotonic() - core_started
        same = core.actions == transitions[:, 1].tolist() and np.array_equal(
            core.visits, np.bincount(transitions[:, 0], minlength=plan.world.n_states)
        )
        summary.graph_equals_core = bool(same)
        write_summary(folder, summary)
        if not same:
            print(f"graph and core runs differ: see {folder}", file=sys.stderr)
            return 1
    print(
        f"results in {folder}: {plan.steps} steps in {finished - launched:.1f} s from the"
        f" nodes' launch; the explorer took {progress.steps_per_second:.0f} steps/s from its"
        " first step"
    )
    return 0


class Stopped(Exception):
    """A signal asked the run to stop while the graph ran (args[0]: its number)."""


class Terminated(Exception):
    """SIGTERM (a `timeout`, a job scheduler, `kill`): stop the graph on the way out, as for
    Ctrl-C."""


def restart_unreachable(
    graph: Graph, stalled_for: float, check_alive: Callable[[], None]
) -> None:
    """Restart the nodes of ``graph`` that a newly joining process cannot reach, the run having
    made no progress for ``stalled_for`` s."""
    from eg_ros.run.graph_client import unreachable

    asked = {node: graph.processes[node] for node in graph.processes if graph.may_restart(node)}
    for node in unreachable(asked, ANSWER_WAIT, check_alive) if asked else []:
        if graph.processes[node] is not asked[node]:
            continue  # died and was respawned while asked: its new process was not
        replaced = ", ".join(replaced_ports(asked[node].pid))
        evidence = replaced and f" (its shared-memory port(s) {replaced} replaced in /dev/shm)"
        graph.restart(
            node,
            f"did not answer a newly joining process within {ANSWER_WAIT:g} s, the run making"
            f" no progress for {stalled_for:g} s or more{evidence}",
        )


def _terminate(*_) -> None:
    raise Terminated()


def main(argv: list[str]) -> int:
    """The command line of scripts/run_experiment.py (also ``python -m eg_ros.run`` once set
    up)."""
    signal.signal(signal.SIGTERM, _terminate)
    answer_stack_requests()
    try:
        return run_experiment(parse_plan(argv))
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
