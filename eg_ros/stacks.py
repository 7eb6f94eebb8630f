"""Where a process's Python threads are, on request: a run that stalls, or a test whose run never
ends, asks every node, so that the failure says where each one waited."""

from __future__ import annotations

import faulthandler
import os
import signal
import time
from pathlib import Path

#: The signal that asks a process of this project for its threads' stacks (`kill -USR1 <pid>`).
STACKS_SIGNAL = signal.SIGUSR1
#: What faulthandler writes above each thread's stack.
_STACK_HEADER = "(most recent call first)"


def answer_stack_requests() -> None:
    """Write every thread's stack to file descriptor 2 on STACKS_SIGNAL (a node's stderr is its
    log).

    faulthandler writes from its C signal handler, without the interpreter: it answers even while
    the main thread is stuck inside rclpy or the middleware, where a Python handler never runs.
    The descriptor, not sys.stderr, which may be an object without one (pytest's capture). A
    crash (SIGSEGV, SIGABRT...) writes the stacks too, before the process ends as it would have."""
    faulthandler.register(STACKS_SIGNAL, file=2, all_threads=True)
    faulthandler.enable(file=2, all_threads=True)


def process_state(pid: int) -> str | None:
    """The kernel's one-letter state of process ``pid`` (R, S, D, T, Z...); None once gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[0]  # the name, in parentheses, may hold spaces


def catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (its SigCgt mask in /proc)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signum - 1) & 1)


def ask_for_stacks(processes: dict[str, int], logs: dict[str, Path], timeout: float = 3.0) -> str:
    """Each process's answer to STACKS_SIGNAL, read from its log, under its name; a stopped or
    gone process is named as such. ``processes``: name -> pid; ``logs``: name -> its stderr's
    file."""
    said: dict[str, str] = {}
    asked: dict[str, int] = {}  # name -> the log's size before the question
    for name, pid in processes.items():
        state = process_state(pid)
        if state is None or state in "ZX":
            said[name] = "gone"
        elif state in "Tt":
            said[name] = f"stopped (state {state}): a stopped process cannot answer"
        elif not catches(pid, STACKS_SIGNAL):  # the signal would end it: still starting
            said[name] = "does not answer stack requests (yet)"
        else:
            asked[name] = logs[name].stat().st_size
            try:
                os.kill(pid, STACKS_SIGNAL)
            except ProcessLookupError:  # it ended since
                said[name] = "gone"
                del asked[name]
    deadline, answers, sizes = time.monotonic() + timeout, {}, {}
    while asked.keys() - answers.keys() and time.monotonic() < deadline:
        time.sleep(0.1)
        for name in asked.keys() - answers.keys():
            text = _read_from(logs[name], asked[name])
            # faulthandler writes a thread at a time: an answer is whole once it stops growing.
            if _STACK_HEADER in text and sizes.get(name) == len(text):
                answers[name] = text
            sizes[name] = len(text)
    for name in asked:
        text = answers.get(name) or _read_from(logs[name], asked[name])
        said[name] = text if _STACK_HEADER in text else f"no answer in {timeout:g} s"
    return "\n".join(f"[{name}] {said[name].rstrip()}" for name in processes)


def _read_from(path: Path, offset: int) -> str:
    with open(path, "rb") as file:
        file.seek(offset)
        return file.read().decode(errors="replace")
