"""The Fast DDS shared-memory ports a process listens on, and whether they are still the ones that
newcomers open: evidence for a node that older processes reach and new ones do not. Linux only
(/proc, /dev/shm); elsewhere every answer is empty."""

from __future__ import annotations

from pathlib import Path

SHM = Path("/dev/shm")
#: Fast DDS's lock file beside a port: held by each process listening on the port.
LOCK_SUFFIX = "_el"


def _locked_inodes(pid: int) -> set[int]:
    inodes = set()
    try:
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return inodes
    for line in lines:
        fields = line.split()
        if "->" not in fields and len(fields) > 5 and fields[4] == str(pid):  # "->": a waiter
            inodes.add(int(fields[5].split(":")[-1]))
    return inodes


def own_ports(pid: int) -> list[Path]:
    """The port files in /dev/shm that process ``pid`` listens on: those whose lock it holds."""
    held = _locked_inodes(pid)
    ports = []
    for lock in SHM.glob(f"fastdds_port*{LOCK_SUFFIX}"):
        try:
            if lock.stat().st_ino in held:
                ports.append(lock.with_name(lock.name[: -len(LOCK_SUFFIX)]))
        except OSError:  # removed meanwhile
            continue
    return sorted(ports)


def replaced_ports(pid: int) -> list[str]:
    """The names of the ports process ``pid`` listens on whose file in /dev/shm is gone or is
    another file than the one it maps: a newcomer writes there, and ``pid`` never reads it."""
    mapped: dict[str, int] = {}
    try:
        lines = Path(f"/proc/{pid}/maps").read_text().splitlines()
    except OSError:
        return []
    for line in lines:
        fields = line.split(maxsplit=5)
        if len(fields) == 6 and fields[5].startswith(f"{SHM}/fastdds_port"):
            mapped[Path(fields[5].split()[0]).name] = int(fields[4])
    replaced = []
    for port in own_ports(pid):
        if port.name not in mapped:
            continue
        try:
            if port.stat().st_ino != mapped[port.name]:
                replaced.append(port.name)
        except FileNotFoundError:
            replaced.append(port.name)
    return sorted(replaced)
