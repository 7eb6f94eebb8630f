"""Two "hosts" on one machine: a pair of network namespaces joined by a veth pair, for testing a
graph split over hosts without a packet reaching the machine's own interfaces
(test/test_two_hosts.py)."""

from __future__ import annotations

import os
import shutil
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

#: The /30 the pair shares: host A is .1, host B is .2 (a range no real network here uses).
SUBNET = "10.213.0"


@dataclass(frozen=True)
class Host:
    namespace: str
    address: str
    peer: str  # the other host's address

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` run inside this host's namespace."""
        return ["ip", "netns", "exec", self.namespace, *argv]


def why_not_possible() -> str | None:
    """The reason namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) to make network namespaces"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    return None


def _ip(*arguments: str) -> None:
    result = subprocess.run(["ip", *arguments], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(arguments)}: {result.stderr.strip()}")


@contextmanager
def two_hosts(tag: str) -> Iterator[tuple[Host, Host]]:
    """Hosts A and B (namespaces ``eg<tag>a``/``eg<tag>b``), removed on the way out whatever
    happened."""
    names = (f"eg{tag}a", f"eg{tag}b")
    hosts = (
        Host(names[0], f"{SUBNET}.1", f"{SUBNET}.2"),
        Host(names[1], f"{SUBNET}.2", f"{SUBNET}.1"),
    )
    made: list[str] = []
    try:
        for name in names:
            _ip("netns", "add", name)
            made.append(name)
        _ip(
            "link",
            "add",
            "veth0",
            "netns",
            names[0],
            "type",
            "veth",
            "peer",
            "name",
            "veth0",
            "netns",
            names[1],
        )
        for host in hosts:
            _ip("-n", host.namespace, "addr", "add", f"{host.address}/30", "dev", "veth0")
            _ip("-n", host.namespace, "link", "set", "lo", "up")
            _ip("-n", host.namespace, "link", "set", "veth0", "up")
            # DDS discovery multicasts to 239.255.0.1: route multicast over the pair.
            _ip("-n", host.namespace, "route", "add", "224.0.0.0/4", "dev", "veth0")
        yield hosts
    finally:
        for name in made:
            # Takes its end of the pair along
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
