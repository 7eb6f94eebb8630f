"""One graph over two hosts: gridworld, model, explorer and the run script on host A, the
empowerment node on host B, where A and B are network namespaces joined by a veth pair (so nothing
reaches the machine's own interfaces). Once with SUBNET discovery, once with LOCALHOST plus static
peers; each run must equal the in-process core run step for step."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="run through scripts/run_tests.py, which sets up ROS 2")

from eg_ros.run.domains import claim_domain_id, handing_over, node_environment  # noqa: E402
from eg_ros.run.supervisor import executable  # noqa: E402
from two_hosts import Host, two_hosts, why_not_possible  # noqa: E402

pytestmark = pytest.mark.process

ROOT = Path(__file__).resolve().parents[1]
DISCOVERY = {
    "subnet": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
    "static peers": {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
}


def host_environment(domain: int, discovery: str, host: Host) -> dict[str, str]:
    env = node_environment(domain)
    env.pop("ROS_STATIC_PEERS", None)
    env.update(DISCOVERY[discovery])
    if discovery == "static peers":
        env["ROS_STATIC_PEERS"] = host.peer
    # With SUBNET, no shared memory between the "hosts": every sample crosses the veth pair, as
    # between machines. With LOCALHOST, rmw_fastrtps sets up its own SHM and UDPv4 transports and
    # ignores this variable, so samples may pass through the /dev/shm the namespaces share; the
    # discovery still crosses the veth pair, to the static peer.
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    return env


@pytest.mark.parametrize("discovery", sorted(DISCOVERY))
def test_a_graph_split_over_two_hosts_equals_the_core_run(tmp_path, discovery):
    reason = why_not_possible()
    if reason:
        pytest.skip(reason)
    out = tmp_path / "run"
    domain, lock = claim_domain_id(None)
    tag = f"{os.getpid() % 100000}{discovery[0]}"
    with two_hosts(tag) as (host_a, host_b):
        log = open(tmp_path / "empowerment.log", "w")
        empowerment = subprocess.Popen(
            host_b.command([str(executable("empowerment"))]),  # learns the world from host A
            env=host_environment(domain, discovery, host_b),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )
        try:
            result = subprocess.run(
                host_a.command([
                    sys.executable,
                    str(ROOT / "scripts" / "run_experiment.py"),
                    "--world",
                    "lava_room",
                    "--criterion",
                    "eg",
                    "--horizon",
                    "2",
                    "--steps",
                    "400",
                    "--seed",
                    "5",
                    "--out",
                    str(out),
                    "--domain-id",
                    str(domain),
                    "--remote",
                    "empowerment",
                    "--compare-core",
                    "--quiet",
                ]),
                # run_experiment.py takes over this test's claim on the domain: no other run can
                # take it between the two.
                env={**host_environment(domain, discovery, host_a), **handing_over(domain, lock)},
                pass_fds=(lock.fileno(),),
                capture_output=True,
                text=True,
                timeout=300,
            )
        finally:
            empowerment.terminate()
            empowerment.wait(timeout=10)
            log.close()
            lock.close()
    empowerment_log = (tmp_path / "empowerment.log").read_text()
    assert result.returncode == 0, result.stderr[-3000:] + empowerment_log[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    print(
        f"{discovery}: {summary['steps_per_second']:.0f} steps/s from the nodes' launch,"
        f" {summary['explorer_steps_per_second']:.0f} from the first step"
    )
    assert (
        summary["graph_equals_core"] is True
        and summary["steps"] == summary["model_transitions"] == 400
    )
    # The gains came from host B: its empowerment node mirrored the model across the pair.
    assert "mirror at sequence 0" in empowerment_log
    assert not (out / "logs" / "empowerment.log").exists()


def test_namespaces_are_removed_whatever_happens():
    reason = why_not_possible()
    if reason:
        pytest.skip(reason)
    tag = f"{os.getpid() % 100000}x"
    with pytest.raises(RuntimeError, match="inside"):
        with two_hosts(tag) as (host_a, _):
            assert (
                subprocess.run(
                    host_a.command(["ip", "link", "show", "veth0"]), capture_output=True
                ).returncode
                == 0
            )
            raise RuntimeError("a failure inside")
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert f"eg{tag}a" not in listed and f"eg{tag}b" not in listed
