"""A process asked where its threads are: the answer from its log, or why there is none."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eg_ros.stacks import STACKS_SIGNAL, ask_for_stacks, catches, process_state

pytestmark = pytest.mark.process
ROOT = Path(__file__).resolve().parents[1]

ANSWERING = f"""
import sys, time
sys.path.insert(0, {str(ROOT)!r})
from eg_ros.stacks import answer_stack_requests
answer_stack_requests()
print("ready", flush=True)
def waiting_here():
    time.sleep(60)
waiting_here()
"""


def test_each_process_says_where_it_waits_or_why_it_cannot(tmp_path):
    logs = {name: tmp_path / f"{name}.log" for name in ("answering", "stopped", "plain", "gone")}
    files = {name: open(path, "w") for name, path in logs.items()}
    started = {
        "answering": [sys.executable, "-c", ANSWERING],
        "stopped": [sys.executable, "-c", ANSWERING],
        "plain": ["sleep", "60"],  # no handler: the signal would end it, so it is not sent
        "gone": ["true"],
    }
    processes = {
        name: subprocess.Popen(command, stdout=files[name], stderr=subprocess.STDOUT)
        for name, command in started.items()
    }
    try:
        processes["gone"].wait()
        deadline = time.monotonic() + 30
        while not all("ready" in logs[n].read_text() for n in ("answering", "stopped")):
            assert time.monotonic() < deadline, "the answering processes did not start"
            time.sleep(0.05)
        processes["stopped"].send_signal(signal.SIGSTOP)
        while process_state(processes["stopped"].pid) != "T":  # the stop is asynchronous
            assert time.monotonic() < deadline, "SIGSTOP did not stop the process"
            time.sleep(0.01)
        assert catches(processes["answering"].pid, STACKS_SIGNAL)
        assert not catches(processes["plain"].pid, STACKS_SIGNAL)
        said = ask_for_stacks({name: p.pid for name, p in processes.items()}, logs)
        lines = said.splitlines()
        assert lines[0].startswith("[answering] ") and "(most recent call first)" in lines[0]
        assert any(" in waiting_here" in line for line in lines)
        assert "[stopped] stopped (state T): a stopped process cannot answer" in lines
        assert "[plain] does not answer stack requests (yet)" in lines
        assert lines[-1] == "[gone] gone"
        assert processes["plain"].poll() is None and processes["answering"].poll() is None
    finally:
        for process in processes.values():
            process.kill()
            process.wait()
        for file in files.values():
            file.close()


def test_a_crash_writes_where_each_thread_was_and_ends_as_before(tmp_path):
    crash = ANSWERING.replace("\nwaiting_here()\n", "\nimport ctypes\nctypes.string_at(0)\n")
    done = subprocess.run([sys.executable, "-c", crash], capture_output=True, text=True)
    assert done.returncode == -signal.SIGSEGV
    assert "Fatal Python error: Segmentation fault" in done.stderr
    assert "(most recent call first)" in done.stderr and "string_at" in done.stderr
