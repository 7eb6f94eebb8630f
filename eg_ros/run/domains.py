"""Domain ids for the runs of one machine: each run (and each test's graph) holds a lock on its
own ``ROS_DOMAIN_ID``, so that graphs started side by side never talk to each other."""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

from eg_ros.run.errors import ExperimentError

DOMAIN_IDS = range(1, 102)  # valid ROS 2 domain ids on Linux with the default port mapping


#: Set by a process that holds a domain's lock for a run script it starts: "<domain>:<fd>", the
#: lock's file descriptor passed to the child (``subprocess.Popen(pass_fds=...)``).
INHERITED_LOCK = "EG_ROS_DOMAIN_LOCK"


#: Where this process's next search for a free domain starts. Each process starts at its own place,
#: so that processes started together do not all contend for the same first domain; then after
#: the domain it claimed last, so that its next graph never meets what is left of the one before
#: (participants the garbage collector has not freed yet stay on their domain).
_search_start = [os.getpid() % len(DOMAIN_IDS)]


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
    start = _search_start[0]
    ordered = list(DOMAIN_IDS[start:]) + list(DOMAIN_IDS[:start])
    candidates = [requested] if requested is not None else ordered
    for domain in candidates:
        handle = open(locks / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if requested is None:
                _search_start[0] = (DOMAIN_IDS.index(domain) + 1) % len(DOMAIN_IDS)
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
