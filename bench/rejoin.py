#!/usr/bin/env python3
"""Does a process that joins a graph, or rejoins it after a SIGKILL, ever stay unheard? Plain
rclpy processes, no eg_ros node: a search for the respawn storm's hang (a node up, but not
discovered by new processes) outside the graph, to tell the middleware's part from ours.

Scenarios, each --runs times:
- respawn: a pinger (publishing 'ping' every 20 ms) stays up; the answerer is SIGKILLed and started
  again at once, so it takes the dead one's participant id and shared-memory port;
- double-kill: the answerer is SIGKILLed twice, a random 0.3 to 3 s apart, and a new pinger joins
  after its third start: both pingers must hear it;
- niced: an answerer at nice 19 stays up beside --hogs busy cores; a new pinger joins each run.
A run fails when a pinger hears no answer within --timeout s. After each run, every live process
is checked for a port it listens on that was replaced in /dev/shm (eg_ros.run.shm_ports), the state
that makes a process unreachable to newcomers. Prints a line per failure and one summary line."""

from __future__ import annotations

import argparse
import queue
import random
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

from eg_ros.run.domains import claim_domain_id, node_environment  # noqa: E402
from eg_ros.run.shm_ports import replaced_ports  # noqa: E402


def answerer(tag: str) -> None:
    """Answer every ping with 'tag:pinger'."""
    import rclpy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node("answerer")
    pong = node.create_publisher(String, "pong", 10)
    node.create_subscription(
        String, "ping", lambda m: pong.publish(String(data=f"{tag}:{m.data}")), 10
    )
    rclpy.spin(node)


def pinger(name: str) -> None:
    """Ping every 20 ms; print the tag of every answer meant for this pinger."""
    import rclpy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(name)
    ping = node.create_publisher(String, "ping", 10)

    def on_pong(message: String) -> None:
        tag, to = message.data.split(":")
        if to == name:
            print(f"PONG {tag}", flush=True)

    node.create_subscription(String, "pong", on_pong, 10)
    node.create_timer(0.02, lambda: ping.publish(String(data=name)))
    rclpy.spin(node)


class Graph:
    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.processes: list[subprocess.Popen] = []
        #: Fast DDS's shared-memory transport errors, from every process's output.
        self.shm_errors: list[str] = []

    def start(self, role: str, name: str, nice: int = 0) -> tuple[subprocess.Popen, queue.Queue]:
        heard: queue.Queue = queue.Queue()
        process = subprocess.Popen(
            ["nice", "-n", str(nice), sys.executable, __file__, "--role", role, "--name", name],
            env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )

        def read() -> None:
            for line in process.stdout:
                if line.startswith("PONG "):
                    heard.put(line.split()[1])
                elif "RTPS_TRANSPORT_SHM" in line:
                    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]|\r", "", line)  # Fast DDS colours
                    self.shm_errors.append(plain.split("] ")[-1].strip())

        threading.Thread(target=read, daemon=True).start()
        self.processes.append(process)
        return process, heard

    def stop(self) -> None:
        for process in self.processes:
            process.kill()
            process.wait()


def hears(heard: queue.Queue, tag: str, since: float, timeout: float) -> float | None:
    """Seconds from ``since`` until an answer from ``tag`` came; None after ``timeout`` s."""
    while time.monotonic() - since < timeout:
        try:
            if heard.get(timeout=0.2) == tag:
                return time.monotonic() - since
        except queue.Empty:
            pass
    return None


def kill(process: subprocess.Popen) -> None:
    process.kill()
    process.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", choices=("respawn", "double-kill", "niced"))
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--hogs", type=int, default=2, help="busy cores beside 'niced'")
    parser.add_argument("--role", choices=("answerer", "pinger"), help=argparse.SUPPRESS)
    parser.add_argument("--name", help=argparse.SUPPRESS)
    arguments = parser.parse_args()
    if arguments.role is not None:
        (answerer if arguments.role == "answerer" else pinger)(arguments.name)
        return 0
    if arguments.scenario is None:
        parser.error("--scenario is required")
    domain, lock = claim_domain_id(None)
    graph = Graph(node_environment(domain))
    chooser = random.Random(1)
    hogs = [subprocess.Popen(["sh", "-c", "while :; do :; done"])
            for _ in range(arguments.hogs if arguments.scenario == "niced" else 0)]
    times, failures, replaced, deaf = [], 0, 0, 0
    try:
        _, old_heard = graph.start("pinger", "old")
        answer = None
        if arguments.scenario == "niced":
            answer, _ = graph.start("answerer", "A", nice=19)
            if hears(old_heard, "A", time.monotonic(), 120.0) is None:  # slow to start, niced
                raise SystemExit("the niced answerer did not answer in 120 s")
        for run in range(arguments.runs):
            listeners = [old_heard]
            if arguments.scenario == "respawn":
                if answer is not None:
                    kill(answer)
                since = time.monotonic()
                answer, _ = graph.start("answerer", f"{run}")
            elif arguments.scenario == "double-kill":
                for life in "ab":
                    answer, _ = graph.start("answerer", f"{run}{life}")
                    time.sleep(chooser.uniform(0.3, 3.0))
                    kill(answer)
                since = time.monotonic()
                answer, _ = graph.start("answerer", f"{run}")
                time.sleep(chooser.uniform(0.3, 3.0))
                joiner, heard = graph.start("pinger", f"new{run}")
                listeners.append(heard)
            else:
                since = time.monotonic()
                joiner, heard = graph.start("pinger", f"new{run}")
                listeners = [heard]
            tag = "A" if arguments.scenario == "niced" else f"{run}"
            waits = [hears(heard, tag, since, arguments.timeout) for heard in listeners]
            for process in graph.processes:
                ports = replaced_ports(process.pid) if process.poll() is None else []
                if not ports:
                    continue
                replaced += 1
                role = " ".join(process.args[-4:])
                # Does a newcomer hear it? Only an answerer can tell.
                heard_by_new = None
                if process is answer:
                    _, probe = graph.start("pinger", f"probe{run}")
                    heard_by_new = hears(probe, tag, time.monotonic(), arguments.timeout)
                    deaf += heard_by_new is None
                print(f"run {run}: live process {process.pid} ({role}) listens on replaced port(s)"
                      f" {ports}; a newcomer heard it after {heard_by_new} s", flush=True)
            if None in waits:
                failures += 1
                print(f"run {run}: a pinger heard no answer in {arguments.timeout:g} s "
                      f"({waits})", flush=True)
            else:
                times.append(max(waits))
            if arguments.scenario != "respawn":
                kill(joiner)
                if arguments.scenario == "double-kill":
                    kill(answer)
            while not old_heard.empty():
                old_heard.get()
    finally:
        graph.stop()
        for hog in hogs:
            hog.kill()
        lock.close()
    times.sort()
    slowest = ""
    if times:
        slowest = f", median {times[len(times) // 2]:.2f} s, slowest {times[-1]:.2f} s"
    print(f"{arguments.scenario}: {arguments.runs} runs, {failures} unheard{slowest}; {replaced}"
          f" time(s) a live process listened on a port replaced in /dev/shm ({deaf} answerer(s)"
          " of them unheard by a newcomer);"
          f" {len(graph.shm_errors)} shared-memory transport error(s)")
    for error in sorted(set(graph.shm_errors)):
        print(f"  {graph.shm_errors.count(error)} x {error}")
    return int(failures > 0)


if __name__ == "__main__":
    raise SystemExit(main())
