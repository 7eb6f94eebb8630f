"""The node processes of a run: started, given their share of the cores, restarted when they
die, stopped whatever happened."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from eg_ros.exit_codes import UNDISCOVERED
from eg_ros.run.errors import ExperimentError
from eg_ros.stacks import ask_for_stacks

#: Nodes whose state survives a restart: the gridworld's and the model's records, the model's
#: snapshot for the empowerment node, the gridworld's state and history for the explorer.
RESPAWNABLE = ("gridworld", "model", "empowerment", "explorer")
#: Respawns of a node that died: beyond them it is a crash that repeats, and the run ends.
MAX_RESPAWNS = 3
#: Restarts of a node alive but not reached by newcomers, or ended as undiscovered: another
#: budget, so that deaths cannot spend what would recover a stall.
MAX_RESTARTS = 3


def executable(node: str) -> Path:
    """The installed executable of a node, found the way `ros2 run` finds it (ament index)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix("eg_ros"))
    except PackageNotFoundError:
        raise ExperimentError(
            "package eg_ros is not built or not on AMENT_PREFIX_PATH; run "
            "python3 scripts/bootstrap.py"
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
    restarts: dict[str, int] = field(default_factory=dict)
    #: Nodes given the smaller share of contended cores once the graph runs (see beside_chain).
    beside_chain: frozenset[str] = frozenset()
    shares_lowered: bool = False

    def start(self, node: str, parameters: dict) -> None:
        arguments = [str(executable(node)), "--ros-args"]
        if self.params_file is not None:
            arguments += ["--params-file", str(self.params_file)]
        for key, value in parameters.items():
            arguments += ["-p", f"{key}:={json.dumps(value) if isinstance(value, str) else value}"]
        log = open(self.log_path(node), "a" if node in self.processes else "w")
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
                    name: {
                        "pid": p.pid,
                        "respawns": self.respawns.get(name, 0),
                        "restarts": self.restarts.get(name, 0),
                        "command": p.args,
                    }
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

    def log_path(self, node: str) -> Path:
        """The file that ``node``'s stdout and stderr go to."""
        return self.folder / "logs" / f"{node}.log"

    def log_tail(self, node: str, lines: int = 15) -> str:
        """The last ``lines`` lines of ``node``'s log."""
        return "\n".join(self.log_path(node).read_text().splitlines()[-lines:])

    def log_tails(self, lines: int = 5) -> str:
        """The last ``lines`` lines of every node's log, each under its node's name."""
        return "\n".join(
            f"[{node}]\n{self.log_tail(node, lines)}" for node in self.processes
        )

    def stacks(self) -> str:
        """Where every node's Python threads are (their stacks, from their logs), each under its
        node's name."""
        return ask_for_stacks(
            {node: process.pid for node, process in self.processes.items()},
            {node: self.log_path(node) for node in self.processes},
        )

    def check_alive(self) -> None:
        for node, process in list(self.processes.items()):
            if process.poll() is None:
                continue
            tail = self.log_tail(node)
            # A node that ended itself (code > 0) gave its reason in its last log lines.
            why = ""
            if process.returncode > 0:
                why = "; its last log lines:\n" + "\n".join(tail.splitlines()[-3:])
            if process.returncode == UNDISCOVERED and self.may_restart(node):
                self._start_again(
                    node, f"ended undiscovered (exit code {UNDISCOVERED})", self.restarts, why
                )
                continue
            if self.may_respawn(node):
                self._start_again(
                    node, f"died with exit code {process.returncode}", self.respawns, why
                )
                continue
            why = f"; respawned {self.respawns.get(node, 0)} times already" if self.respawn else ""
            raise ExperimentError(
                f"node '{node}' died with exit code {process.returncode}{why}; its last log "
                f"lines:\n{tail}"
            )

    def may_respawn(self, node: str) -> bool:
        """Whether ``node`` is this graph's to start again after its death, with respawns left."""
        return self._ours(node) and self.respawns.get(node, 0) < MAX_RESPAWNS

    def may_restart(self, node: str) -> bool:
        """Whether ``node`` is this graph's to restart while alive, with restarts left."""
        return self._ours(node) and self.restarts.get(node, 0) < MAX_RESTARTS

    def _ours(self, node: str) -> bool:
        return self.respawn and node in RESPAWNABLE and node in self.processes

    def restart(self, node: str, why: str) -> None:
        """End ``node``'s live process and start it again, on its budget of restarts."""
        process = self.processes[node]
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)  # also ends a stopped process
            process.wait()
        self._start_again(node, why, self.restarts)

    def _start_again(self, node: str, why: str, counts: dict[str, int], details: str = "") -> None:
        counts[node] = counts.get(node, 0) + 1
        if counts is self.respawns:
            doing, limit = "respawning", MAX_RESPAWNS
        else:
            doing, limit = "restarting", MAX_RESTARTS
        print(
            f"\nnode '{node}' {why}; {doing} it ({counts[node]} of at most {limit}){details}",
            file=sys.stderr,
            flush=True,
        )
        self.start(node, self.parameters[node])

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
